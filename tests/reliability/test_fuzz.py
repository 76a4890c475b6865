"""Fuzzing the bus: random, mutated and adversarial payloads against ``decode`` and against every
handler the services subscribe; nothing but DecodeError escapes decoding, no decoded message
makes a handler raise, memory stays bounded, and a valid message is still handled afterwards.

Bounded here (``ELDERCARE_FUZZ_EXAMPLES``, default 150 per property); ``make fuzz`` runs long."""
from __future__ import annotations

import json
import re
import struct
import tracemalloc
import zlib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.alarm.service import AlarmService
from services.capture.service import CaptureService
from services.common import keys
from services.common.messages import DecodeError, ServiceStatus, decode, encode, json_depth
from services.common.schema import AlarmEvent, CameraState, ColourModel, ColourModels, Masks, Track, Tracks, pack_masks
from services.notify.service import NotifyService
from services.tracker.service import TrackerService

from .conftest import FUZZ, make_site, site_dict

SITE = "grandma-flat"
MEMORY_BOUND = 16 << 20  # bytes one fuzzed payload may allocate while decoded and handled
W, H = 320, 240


def valid_messages() -> list:
    t = Track(3, 2.0, 1.5, 0.9, cameras=["cam1"]).to_dict()
    motion = np.zeros((H, W), bool)
    motion[100:150, 80:120] = True
    return [
        Tracks(room="living", iteration=5, tracks=[t], lost=[]),
        CameraState(room="living", camera="cam1", state="online", fps=15.0, last_frame_age_s=0.1),
        AlarmEvent(alarm_id="fall-living-1", room="living", kind="fall", state="confirmed", x=2.0, y=1.5, z=0.1,
                   started_ns=1_700_000_000_000_000_000, track_id=3),
        ColourModels(room="living", races=[ColourModel(1, [(0, 10, 50, 255, 50, 255)], {"cam1": (1, 2, 30, 40)}).to_dict()]),
        Masks(room="living", camera="cam1", width=W, height=H, motion=pack_masks(motion), races=[1],
              colour=pack_masks(motion[None]), race_hist=[[1] * 32], race_cover=[0.1]),
        ServiceStatus(service="alarm", instance="main", ready=True, reasons=[]),
    ]


VALID = [encode(m) for m in valid_messages()]


class Handlers:
    """Every bus handler of every service, on services built but not started (no bus session)."""

    def __init__(self, data_dir):
        site = make_site(site_dict(data_dir))
        self.alarm = AlarmService(site, data_dir=data_dir / "alarm")
        self.notify = NotifyService(site, data_dir=data_dir / "notify")
        self.tracker = TrackerService(site, "living")
        self.capture = CaptureService(site, "living", "cam1")
        self.by_kind = {
            "tracks": [(keys.tracks(SITE, "living"), self.alarm._on_tracks), (keys.tracks(SITE, "living"), self.alarm.dashboard.on_tracks)],
            "camera-state": [(keys.camera_state(SITE, "living", "cam1"), self.alarm._on_camera_state),
                             (keys.camera_state(SITE, "living", "cam1"), self.alarm.dashboard.on_camera_state),
                             (keys.camera_state(SITE, "living", "cam1"), self.tracker._on_state)],
            "alarm": [(keys.alarm(SITE, "living", "fall-living-1"), self.notify._on_event),
                      (keys.alarm(SITE, "living", "fall-living-1"), self.alarm.dashboard._on_alarm)],
            "colour-models": [(keys.colour_models(SITE, "living"), self.capture._on_models)],
            "masks": [(keys.masks(SITE, "living", "cam1"), self.tracker._on_masks)],
            "status": [(keys.status(SITE, "alarm", "main"), self.alarm.dashboard._on_status)],
        }

    def handle(self, msg) -> None:
        """Every handler of the message's kind; a raise fails the test."""
        for key, handler in self.by_kind[msg.KIND]:
            handler(key, msg)


@pytest.fixture(scope="module")
def handlers(tmp_path_factory):
    h = Handlers(tmp_path_factory.mktemp("fuzz"))
    yield h
    h.alarm.store.close()
    h.notify.outbox.close()


def decode_and_handle(handlers: Handlers, payload: bytes) -> None:
    """Decode and handle one payload; what that allocates stays far below the size of any bomb."""
    tracemalloc.start()
    try:
        try:
            msg = decode(payload)
        except DecodeError:
            return
        handlers.handle(msg)
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert peak < MEMORY_BOUND, f"{peak / 2**20:.1f} MB for a payload of {len(payload)} bytes"


def envelope(header_text: bytes, blobs: bytes = b"") -> bytes:
    return b"ECM\x01" + struct.pack(">I", len(header_text)) + header_text + blobs


# ------------------------------------------------------------------ strategies
JSON_ODD = st.sampled_from([float("nan"), float("inf"), float("-inf"), 10**25, -10**25, 2**63, 1e308, -0.0, True, None, "", "é" * 3])
JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=20) | JSON_ODD,
                    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner, max_size=5), max_leaves=30)
FIELDS = {m.KIND: [n for n in m.__dataclass_fields__ if n not in ("t_ns", "seq", "src")] for m in valid_messages()}
TRACK_KEYS = ["id", "x", "y", "z", "vx", "vy", "vz", "fitness", "colour", "age_s", "cameras", "merged_into", "extra"]
TRACK = st.dictionaries(st.sampled_from(TRACK_KEYS), JSON | st.floats(-20, 20), max_size=12)


@st.composite
def adversarial(draw):
    kind = draw(st.sampled_from(sorted(FIELDS)))
    names = draw(st.lists(st.sampled_from(FIELDS[kind]), unique=True, max_size=len(FIELDS[kind])))
    body = {}
    for n in names:
        if n in ("tracks", "lost"):
            body[n] = draw(st.lists(TRACK, max_size=4))
        elif n == "races" and kind == "colour-models":
            body[n] = draw(st.lists(st.dictionaries(st.sampled_from(["race", "boxes", "roi", "person", "still"]), JSON, max_size=5), max_size=3))
        else:
            body[n] = draw(JSON)
    header = {"kind": kind, "v": draw(st.sampled_from([1, 1, 1, 2, "1", None])), "t": draw(st.integers(-1, 2**64) | JSON_ODD),
              "seq": draw(st.integers(-2**64, 2**64)), "src": draw(st.text(max_size=10)), "body": body}
    blobs = draw(st.lists(st.binary(max_size=64), max_size=3))
    header["blobs"] = [len(b) for b in blobs] if draw(st.booleans()) else draw(JSON)
    text = json.dumps(header, allow_nan=True).encode()
    return envelope(text, b"".join(blobs))


@st.composite
def mutated(draw):
    data = bytearray(draw(st.sampled_from(VALID)))
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "cut", "insert", "dup"]))
        i = draw(st.integers(0, max(0, len(data) - 1)))
        if op == "flip" and data:
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "cut":
            del data[i:i + draw(st.integers(1, 16))]
        elif op == "insert":
            data[i:i] = draw(st.binary(min_size=1, max_size=8))
        else:
            data[i:i] = data[i:i + draw(st.integers(1, 32))]
    return bytes(data)


COORD = st.floats(-1e4, 1e4, allow_nan=False)
TYPED_TRACK = st.fixed_dictionaries(
    {"id": st.integers(-(2**62), 2**62), "x": COORD, "y": COORD, "z": COORD},
    optional={"vx": COORD, "vy": COORD, "vz": COORD, "fitness": st.floats(-1e12, 1e12), "age_s": st.floats(0, 1e10),
              "colour": st.text(max_size=10), "cameras": st.lists(st.sampled_from(["cam1", "cam2", "nope"]), max_size=3),
              "merged_into": st.none() | st.integers(0, 10)})
NAME = st.sampled_from(["living", "bedroom", "attic", ""])
TYPED = st.one_of(
    st.builds(Tracks, room=NAME, iteration=st.integers(0, 2**62), tracks=st.lists(TYPED_TRACK, max_size=6),
              lost=st.lists(TYPED_TRACK, max_size=3), t_ns=st.integers(0, 7_258_118_400 * 10**9)),
    st.builds(CameraState, room=NAME, camera=st.sampled_from(["cam1", "cam9"]), state=st.sampled_from(["online", "offline", "reconnecting"]),
              fps=st.floats(0, 1000), last_frame_age_s=st.none() | st.floats(0, 1e10), reconnects=st.integers(0, 2**62),
              t_ns=st.integers(0, 7_258_118_400 * 10**9)),
    st.builds(AlarmEvent, alarm_id=st.text(min_size=1, max_size=30), room=NAME, kind=st.sampled_from(["fall", "zone", "inactivity", "camera_offline", "not_watching"]),
              state=st.sampled_from(["suspected", "confirmed", "acknowledged", "resolved", "cancelled"]), reason=st.text(max_size=30),
              track_id=st.none() | st.integers(-(2**62), 2**62), x=st.none() | COORD, y=st.none() | COORD, z=st.none() | COORD,
              started_ns=st.integers(0, 7_258_118_400 * 10**9), person=st.none() | st.text(max_size=10),
              zone=st.none() | st.text(max_size=10), camera=st.none() | st.text(max_size=10)),
    st.builds(ColourModels, room=NAME, races=st.lists(st.builds(
        lambda race, boxes, roi, still: ColourModel(race, boxes, roi, roi, still).to_dict(),
        st.integers(0, 2**31), st.lists(st.tuples(*[st.integers(0, 255)] * 6), max_size=3),
        st.dictionaries(st.sampled_from(["cam1", "cam2"]), st.tuples(*[st.integers(-(2**16), 2**16)] * 4), max_size=2), st.booleans()),
        max_size=4)),
)


# ------------------------------------------------------------------ properties
@FUZZ
@given(TYPED)
def test_every_message_decode_accepts_is_handled_without_an_exception(handlers, msg):
    """Well-typed, in-range values that no real sender would send (a person at x = -9999 m, a fall
    in the attic, an alarm from 2199): decoded, and every handler copes."""
    handlers.handle(decode(encode(msg)))


@FUZZ
@given(st.binary(max_size=2048))
def test_random_bytes_raise_only_decode_error(data):
    try:
        decode(data)
    except DecodeError:
        pass


@FUZZ
@given(mutated())
def test_mutated_valid_messages_are_rejected_or_handled(handlers, payload):
    decode_and_handle(handlers, payload)


@FUZZ
@given(adversarial())
def test_adversarial_headers_are_rejected_or_handled(handlers, payload):
    decode_and_handle(handlers, payload)


# ------------------------------------------------------- the issue's payloads
def with_header(msg, **body) -> bytes:
    raw = encode(msg)
    hlen = struct.unpack_from(">I", raw, 4)[0]
    header = json.loads(raw[8:8 + hlen])
    header["body"].update(body)
    return envelope(json.dumps(header, allow_nan=True).encode(), raw[8 + hlen:])


def test_the_payloads_of_the_issue_are_each_a_decode_error_naming_the_problem():
    track = Tracks(room="living", tracks=[])
    deep = b'{"kind":"tracks","v":1,"t":1,"seq":1,"body":{"tracks":' + b"[" * 1000 + b"]" * 1000 + b"}}"
    assert len(deep) < 2100 and json_depth(deep) == 1002
    cases = {
        "nested 1002 deep": envelope(deep),
        "not a number JSON allows": envelope(b'{"kind":"tracks","v":1,"t":1,"seq":1,"body":{"tracks":[{"$blob": Infinity}]}}'),
        "10000000000000000000000000 is out of range": with_header(AlarmEvent(alarm_id="a", state="confirmed"), started_ns=10**25),
        "out of range": with_header(AlarmEvent(alarm_id="a", state="confirmed"), started_ns=10**19),
        "2000 items (at most 16)": with_header(Masks(room="living", camera="cam1", width=W, height=H), races=list(range(2000))),
        "65 items": with_header(track, tracks=[{"id": i, "x": 0, "y": 0, "z": 0} for i in range(65)]),
        "x must be a finite number": with_header(track, tracks=[{"id": 1, "x": "a", "y": 0, "z": 0}]),
    }
    for reason, payload in cases.items():
        with pytest.raises(DecodeError, match=re.escape(reason)):
            decode(payload)


def test_track_ids_of_alarm_events_are_an_optional_list_of_at_most_64_integers():
    ev = AlarmEvent(alarm_id="a", state="confirmed")
    for bad, reason in (([1] * 65, "65 items"), (["x"], "must be an integer"), (7, "must be a list")):
        object.__setattr__(ev, "track_ids", bad)
        with pytest.raises(DecodeError, match=reason):
            ev.validate()
    object.__setattr__(ev, "track_ids", [1, 2, 3])
    ev.validate()


def test_a_masks_bomb_is_refused_after_inflating_no_more_than_the_declared_size(handlers):
    """0.1 MB that would inflate to 100 MB: the tracker inflates at most the declared mask size."""
    bomb = zlib.compress(bytes(100 << 20), 9)
    msg = decode(encode(Masks(room="living", camera="cam1", width=W, height=H, motion=bomb)))
    before = handlers.tracker.bad_masks
    tracemalloc.start()
    try:
        handlers.tracker._on_masks(keys.masks(SITE, "living", "cam1"), msg)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert handlers.tracker.bad_masks == before + 1
    assert peak < 4 << 20, f"peak {peak / 2**20:.1f} MB while refusing a bomb"
    with pytest.raises(DecodeError, match="inflates to 9601 or more bytes, expected 9600"):
        msg.to_frame()


def test_after_all_that_a_valid_message_of_each_kind_is_still_handled(handlers):
    for payload in VALID:
        handlers.handle(decode(payload))
    assert handlers.tracker._latest["cam1"][1].motion.sum() == 50 * 40
    assert handlers.capture.models and handlers.capture.models[0].race == 1
    assert "fall-living-1" in handlers.notify.core.cases


def test_the_ghosts_a_camera_reports_reach_the_tracker_once_though_newer_masks_replace_theirs(handlers):
    """The tracker steps on the newest masks of each camera; a masks message that carried healed
    ghosts and was replaced before a step would take them along, and the race on them would live
    on. Each step gets the ghosts that arrived since the last one, once (and the races capture named
    with them, whose colours were the room's there)."""
    tracker, key = handlers.tracker, keys.masks(SITE, "living", "cam1")
    motion = np.zeros((H, W), bool)
    for ghosts, room in (([[10, 20, 40, 80]], [3]), ([], []), ([[100, 100, 120, 140]], [5, 3])):
        tracker._on_masks(key, decode(encode(Masks(room="living", camera="cam1", width=W, height=H, motion=pack_masks(motion),
                                                  ghosts=ghosts, room_colours=room))))
    current = tracker._current()["cam1"]
    assert current.ghosts == [(10, 20, 40, 80), (100, 100, 120, 140)]
    assert current.room_colours == [3, 5]  # the races named with them (they learnt the room's colours on a ghost)
    again = tracker._current()["cam1"]
    assert again.ghosts == [] and again.room_colours == []  # the same masks again: no ghost twice


def test_masks_and_camera_states_are_believed_only_on_their_own_cameras_key(handlers):
    """The router lets each capture put on its own camera's keys only; a capture whose process an
    attacker took over (it decodes streams from IP cameras) must not speak for the room's other
    cameras: masks or a state whose camera differs from their key's are counted and dropped."""
    tracker = handlers.tracker
    motion = np.zeros((H, W), bool)
    masks, states = tracker.bad_masks, tracker.bad_states
    tracker._latest.pop("cam2", None)
    tracker._camera_state.pop("cam2", None)
    forged = Masks(room="living", camera="cam2", width=W, height=H, motion=pack_masks(motion))
    tracker._on_masks(keys.masks(SITE, "living", "cam1"), decode(encode(forged)))
    tracker._on_state(keys.camera_state(SITE, "living", "cam1"), CameraState(room="living", camera="cam2", state="online"))
    tracker._on_state(keys.camera_state(SITE, "living", "cam9"), CameraState(room="living", camera="cam9", state="online"))
    assert (tracker.bad_masks, tracker.bad_states) == (masks + 1, states + 2)
    assert "cam2" not in tracker._latest and "cam2" not in tracker._camera_state and "cam9" not in tracker._camera_state
    tracker._on_masks(keys.masks(SITE, "living", "cam2"), decode(encode(forged)))  # on its own key: taken
    assert "cam2" in tracker._latest and tracker.bad_masks == masks + 1
