"""The notify part of the site file: mistakes are named by their path."""
import pytest

from services.common.config import ConfigError

from .conftest import make_site, site_data


@pytest.mark.parametrize("change,message", [
    (lambda d: d["contacts"][1].pop("phone"), "contacts[1]: channels sms and call need a phone number"),
    (lambda d: d["contacts"][0].update(channels=["webhook"]), "contacts[0]: channel webhook needs a webhook_url"),
    (lambda d: d["contacts"][0].update(channels=[]), "contacts[0]: a contact needs at least one channel"),
    (lambda d: d["escalation"].update(policies={"fall": {"mode": "shout"}}), "escalation.policies.fall.mode: Input should be 'escalate', 'technical' or 'ignore'"),
    (lambda d: d["escalation"].update(policies={"flood": {}}), "escalation.policies.flood: Input should be 'fall', 'zone', 'inactivity', 'camera_offline' or 'not_watching'"),
    (lambda d: d["notify"].update(public_base_url="notify.example.org"), "notify: public_base_url must start with http:// or https:// (got 'notify.example.org')"),
    (lambda d: d["notify"].update(retry_initial_s=5, retry_max_s=1), "notify: retry_max_s must not be below retry_initial_s"),
])
def test_notify_config_errors_name_their_path(tmp_path, change, message):
    data = site_data(tmp_path)
    change(data)
    with pytest.raises(ConfigError) as exc:
        make_site(data)
    assert exc.value.errors == [message]


def test_policies_keep_the_defaults_for_kinds_the_site_does_not_mention(tmp_path):
    data = site_data(tmp_path)
    data["escalation"]["policies"] = {"zone": {"calls": False}}
    site = make_site(data)
    pol = site.escalation.policies
    assert (pol["zone"].mode, pol["zone"].calls) == ("escalate", False)
    assert (pol["camera_offline"].mode, pol["fall"].mode) == ("technical", "escalate")
