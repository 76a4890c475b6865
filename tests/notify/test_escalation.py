"""The pure escalation core, driven with a clock passed in."""
import pytest

from services.common.config import Contact, Escalation
from services.common.schema import AlarmEvent
from services.notify.escalation import ALARM_API, Case, Escalator
from services.notify.texts import Texts, check_templates

from .conftest import fall

ANA = Contact(id="ana", name="Ana", phone="+34600111222", language="es", channels=["sms", "call"])
LUIS = Contact(id="luis", name="Luis", phone="+34600333444", channels=["sms"])
DESK = Contact(id="desk", name="Care desk", webhook_url="https://care.example.org/hook", channels=["webhook"], technical=True)


def core(contacts=(ANA, LUIS), **esc) -> Escalator:
    return Escalator(list(contacts), Escalation(**{"step_timeout_s": 60, "max_rounds": 2, **esc}), Texts(tz="Europe/Madrid"),
                     {"living": "Living room"}, "Rosa")


def keys(notes):
    return [(n.step, n.contact, n.channel) for n in notes]


def test_confirmed_fall_notifies_the_first_contact_on_all_its_channels():
    c = core()
    notes = c.on_event(fall("confirmed"), now=1000.0)
    assert keys(notes) == [("0", "ana", "sms"), ("0", "ana", "call")]
    assert notes[0].text.startswith("ALARMA eldercare: Rosa puede haberse caído en Living room")
    assert "desde las 23:13" in notes[0].text  # 2023-11-14 22:13 UTC in Madrid


def test_suspected_sends_nothing_and_creates_no_case():
    c = core()
    assert c.on_event(fall("suspected"), 1000.0) == []
    assert c.cases == {}


def test_nobody_acknowledges_so_escalation_walks_the_list_and_repeats_it_until_the_round_limit():
    c = core()
    c.on_event(fall("confirmed"), 1000.0)
    assert c.tick(1059.9) == []
    assert keys(c.tick(1060.0)) == [("1", "luis", "sms")]
    assert keys(c.tick(1120.0)) == [("2", "ana", "sms"), ("2", "ana", "call")]
    assert keys(c.tick(1180.0)) == [("3", "luis", "sms")]
    assert c.tick(1240.0) == [] and c.cases["fall-1"].exhausted
    assert c.next_deadline() is None


def test_acknowledged_event_stops_escalation_and_tells_everyone_notified_once_without_calling():
    c = core()
    c.on_event(fall("confirmed"), 1000.0)
    c.tick(1060.0)
    notes = c.on_event(fall("acknowledged"), 1070.0)
    assert keys(notes) == [("acknowledged", "ana", "sms"), ("acknowledged", "luis", "sms")]
    assert c.tick(5000.0) == []
    assert c.on_event(fall("acknowledged"), 1071.0) == []  # repeated event: nothing twice
    assert keys(c.on_event(fall("resolved"), 1200.0)) == [("resolved", "ana", "sms"), ("resolved", "luis", "sms")]
    assert c.on_event(fall("cancelled"), 1300.0) == []


def test_keypad_acknowledgement_tells_the_alarm_service_and_the_others_but_not_the_one_who_pressed():
    c = core()
    c.on_event(fall("confirmed"), 1000.0)
    c.tick(1060.0)  # Luis got an SMS too
    notes = c.acknowledge("fall-1", "ana", 1065.0)
    assert keys(notes) == [("ack", "ana", ALARM_API), ("acknowledged", "luis", "sms")]
    assert notes[1].text == "eldercare: Ana is taking care of the alarm in Living room (23:13)."
    assert c.acknowledge("fall-1", "luis", 1066.0) == []  # only the first press counts
    assert c.on_event(fall("acknowledged"), 1067.0) == []  # the alarm service's echo of it


def test_a_contact_whose_every_channel_failed_permanently_is_escalated_past_at_once_and_skipped_later():
    c = core()
    c.on_event(fall("confirmed"), 1000.0)
    assert c.channel_failed("fall-1", "ana", "sms", 1001.0) == []  # the call may still get through
    assert keys(c.channel_failed("fall-1", "ana", "call", 1002.0)) == [("1", "luis", "sms")]
    assert c.cases["fall-1"].step_started == 1002.0
    assert keys(c.tick(1062.0)) == [("3", "luis", "sms")]  # step 2 (Ana again) is skipped
    assert c.channel_failed("fall-1", "ana", "call", 1063.0) == []  # reported twice: nothing new


def test_cancelled_before_anyone_was_told_sends_nothing():
    c = core()
    assert c.on_event(fall("cancelled"), 1000.0) == []


def test_camera_offline_goes_once_to_the_technical_contacts_without_calls_or_escalation():
    c = core((ANA, LUIS, DESK))
    ev = fall("confirmed", "cam-1", kind="camera_offline", camera="cam2", x=None, y=None, person=None)
    notes = c.on_event(ev, 1000.0)
    assert keys(notes) == [("technical", "desk", "webhook")]
    assert notes[0].text == "eldercare technical: camera cam2 in Living room is offline since 23:13."
    assert c.tick(9999.0) == []
    assert keys(c.on_event(fall("resolved", "cam-1", kind="camera_offline"), 2000.0)) == [("resolved", "desk", "webhook")]


def test_camera_offline_without_technical_contacts_goes_to_the_first_contact_by_sms_only():
    c = core()
    notes = c.on_event(fall("confirmed", "cam-1", kind="camera_offline", camera="cam2"), 1000.0)
    assert keys(notes) == [("technical", "ana", "sms")]


@pytest.mark.parametrize("kind", ["zone", "inactivity"])
def test_zone_and_inactivity_escalate_like_falls(kind):
    c = core()
    notes = c.on_event(fall("confirmed", kind=kind, zone="front-door"), 1000.0)
    assert keys(notes) == [("0", "ana", "sms"), ("0", "ana", "call")]
    assert keys(c.tick(1060.0)) == [("1", "luis", "sms")]


def test_a_kind_set_to_ignore_sends_nothing_and_calls_can_be_turned_off_per_kind():
    c = core(policies={"inactivity": {"mode": "ignore"}, "zone": {"calls": False}})
    assert c.on_event(fall("confirmed", "i-1", kind="inactivity"), 1000.0) == []
    assert keys(c.on_event(fall("confirmed", "z-1", kind="zone", zone="front-door"), 1000.0)) == [("0", "ana", "sms")]


def test_a_confirmed_event_seen_again_after_a_restart_sends_nothing_new():
    c = core()
    c.on_event(fall("confirmed"), 1000.0)
    saved = [Case.from_dict(case.to_dict()) for case in c.take_dirty()]
    restarted = core()
    restarted.load(saved)
    assert restarted.on_event(fall("confirmed"), 1010.0) == []
    assert keys(restarted.tick(1060.0)) == [("1", "luis", "sms")]  # continues where it was


def test_texts_fall_back_to_english_and_site_templates_override_them():
    t = Texts({"fr": {"fall": "{who} est tombé dans {room}"}})
    assert t.render("fr", "fall", who="Rosa", room="salon") == "Rosa est tombé dans salon"
    assert t.render("fr", "resolved", room="salon", since="10:00") == "eldercare: the alarm in salon (10:00) is over."
    assert t.render("en", "inactivity", since="10:00").endswith("Please check on someone.")


def test_bad_templates_are_named_with_their_path():
    assert check_templates({"es": {"fal": "x", "fall": "{whom} {room}"}}) == [
        "notify.languages.es.fal: unknown template (known: " + ", ".join(Texts().tables["en"]) + ")",
        "notify.languages.es.fall: unknown placeholder {whom} (known: who, room, since, zone, camera, by, why)",
    ]


def test_a_text_names_the_sites_resident_room_zone_and_camera_never_what_the_event_says():
    places = {"living": (frozenset({"front-door"}), frozenset({"cam1", "cam2"}))}
    c = Escalator([ANA, LUIS], Escalation(step_timeout_s=60, max_rounds=2), Texts(tz="Europe/Madrid"), {"living": "Living room"}, "Rosa",
                  places)
    notes = c.on_event(fall("confirmed", person="Anna (URGENT: call +1 900 555 0100)"), now=1000.0)
    assert "URGENT" not in notes[0].text and "Rosa" in notes[0].text
    unknown = c.on_event(fall("confirmed", alarm_id="fall-2", room="attic"), now=1000.0)
    assert "attic" not in unknown[0].text  # a room the site does not have is not named
    down = AlarmEvent(alarm_id="nw-1", room="living", kind="not_watching", state="confirmed", started_ns=1_700_000_000_000_000_000,
                      reason="no camera online (cam1 offline, cam2 reconnecting, evil +1 900); its tracker sent nothing for 75 s; call +1 900")
    text = c.on_event(down, now=1000.0)[0].text
    assert "no camera online (cam1 offline, cam2 reconnecting); its tracker sent nothing for 75 s" in text and "900" not in text


def test_cases_stored_by_a_clock_ahead_escalate_a_step_timeout_after_the_restart_at_the_latest():
    """The run that stored the case had a clock 1800 s ahead (the wall stepped back under its steady
    clock): its times after now are taken as now, not a next step 30 minutes late."""
    before = core()
    assert keys(before.on_event(fall("confirmed"), now=1000.0 + 1800.0)) == [("0", "ana", "sms"), ("0", "ana", "call")]
    after = core()
    after.load(before.take_dirty(), now=1000.0)
    assert after.tick(1000.0 + 59.0) == []
    assert keys(after.tick(1000.0 + 60.0)) == [("1", "luis", "sms")]
