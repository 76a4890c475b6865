"""What ``eldercare deploy bus-secrets`` writes, and what it refuses (no router needed)."""
from __future__ import annotations

import stat

import pytest
import zenoh

from services.common import buspolicy
from services.common.config import load_site
from services.deploy.bussecrets import BusSecretsError, parse_boxes

from .secured import cli, read_json5, write_site


@pytest.fixture
def site_file(tmp_path):
    return write_site(tmp_path, 7447)


def test_one_password_per_service_instance_only_its_owner_reads(site_file, tmp_path):
    out = tmp_path / "bus"
    r = cli("deploy", "bus-secrets", str(site_file), "--out", str(out))
    assert r.returncode == 0, r.stderr
    users = sorted(p.name for p in (out / "main" / "passwords").iterdir())
    assert users == sorted(["capture.living.cam1", "capture.living.cam2", "capture.living.cam3", "capture.living.cam4",
                            "capture.bedroom.cam1", "capture.bedroom.cam2", "tracker.living", "tracker.bedroom",
                            "alarm", "notify", "operator"])
    passwords = {u: (out / "main" / "passwords" / u).read_text().strip() for u in users}
    assert len(set(passwords.values())) == len(users) and all(len(p) >= 32 for p in passwords.values())
    dictionary = (out / "main" / "router" / "usrpwd.txt").read_text().splitlines()
    assert sorted(dictionary) == sorted(f"{u}:{p}" for u, p in passwords.items())
    for f in [*(out / "main" / "passwords").iterdir(), *(out / "main" / "router").iterdir()]:
        assert stat.S_IMODE(f.stat().st_mode) == 0o600, f
    # nothing of it in the site's directory, and Zenoh's own parser takes the router configuration
    assert sorted(p.name for p in site_file.parent.iterdir()) == ["site.yaml"]
    conf = zenoh.Config.from_file(str(out / "main" / "router" / "router.json5"))
    assert '"default_permission":"deny"' in conf.get_json("access_control").replace(" ", "")
    assert read_json5(out / "main" / "router" / "router.json5")["transport"]["auth"]["usrpwd"]["dictionary_file"] == "/etc/zenoh/usrpwd.txt"


def test_a_rerun_keeps_the_passwords_and_rotate_changes_them(site_file, tmp_path):
    out = tmp_path / "bus"
    assert cli("deploy", "bus-secrets", str(site_file), "--out", str(out)).returncode == 0
    before = (out / "main" / "passwords" / "alarm").read_text()
    assert cli("deploy", "bus-secrets", str(site_file), "--out", str(out)).returncode == 0
    assert (out / "main" / "passwords" / "alarm").read_text() == before
    assert cli("deploy", "bus-secrets", str(site_file), "--out", str(out), "--rotate").returncode == 0
    assert (out / "main" / "passwords" / "alarm").read_text() != before


def test_secrets_are_refused_inside_the_sites_directory(site_file):
    r = cli("deploy", "bus-secrets", str(site_file), "--out", str(site_file.parent / "bus"))
    assert r.returncode == 2 and "every container mounts" in r.stderr
    assert not (site_file.parent / "bus").exists()


@pytest.mark.parametrize("boxes, message", [
    (["main=living,site"], "room bedroom is on 0 boxes"),
    (["main=living,bedroom,site", "bed=bedroom"], "room bedroom is on 2 boxes"),
    (["main=living", "bed=bedroom"], "exactly one box must run the site services"),
    (["main=living,site", "bed=bedroom,attic"], "no room attic"),
    (["main=living,site", "main=bedroom"], "a box name is repeated"),
    (["ma.in=living,bedroom,site"], "box name 'ma.in'"),
])
def test_boxes_that_do_not_fit_the_site_are_refused_with_the_reason(site_file, boxes, message):
    with pytest.raises(BusSecretsError) as exc:
        parse_boxes(load_site(site_file), boxes)
    assert any(message in p for p in exc.value.problems), exc.value.problems


def test_the_mqtt_bridge_gets_an_identity_only_when_enabled(tmp_path):
    off = buspolicy.identities(load_site(write_site(tmp_path / "a", 7447)))
    on = buspolicy.identities(load_site(write_site(tmp_path / "b", 7447, mqtt=True)))
    assert "mqtt" not in {i.user for i in off}
    mqtt = next(i for i in on if i.user == "mqtt")
    assert mqtt.publish == ("eldercare/grandma-flat/status/mqtt/main",) and "eldercare/grandma-flat/*/alarms/*" in mqtt.subscribe

