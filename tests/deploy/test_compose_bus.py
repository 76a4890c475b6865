"""``eldercare deploy compose`` and the bus secrets: generated beside the compose file, kept, shared
with the containers only, and refused where every container would see them."""
from __future__ import annotations

import json
import stat
from pathlib import Path

import yaml

from services.cli import main

from .spec import EXAMPLE_DIR, example_data, problems


def _project(tmp_path: Path, data: dict | None = None) -> Path:
    """A project directory as a user has it: site/site.yaml (calibration files by absolute path)."""
    data = data or example_data()
    for room in data["rooms"]:
        for cam in room["cameras"]:
            if "file" in cam["calibration"]:
                cam["calibration"]["file"] = str(EXAMPLE_DIR / cam["calibration"]["file"])
    (tmp_path / "site").mkdir(exist_ok=True)
    (tmp_path / "site" / "site.yaml").write_text(yaml.safe_dump(data))
    return tmp_path


def _compose(capsys, monkeypatch, project: Path, *args: str) -> tuple[int, str]:
    monkeypatch.chdir(project)
    rc = main(["deploy", "compose", "site/site.yaml", "--out", "docker-compose.yml", *args])
    return rc, capsys.readouterr().err


def _router(project: Path, box: str = "main") -> dict:
    text = (project / "deploy" / "bus" / box / "router" / "router.json5").read_text()
    return json.loads("".join(line for line in text.splitlines(keepends=True) if not line.startswith("//")))


def test_compose_generates_one_password_per_service_and_the_routers_access_control(tmp_path, capsys, monkeypatch):
    project = _project(tmp_path)
    rc, err = _compose(capsys, monkeypatch, project)
    assert rc == 0, err
    doc = yaml.safe_load((project / "docker-compose.yml").read_text())
    assert problems(doc) == []
    bus = project / "deploy" / "bus"
    users = {s["environment"]["ELDERCARE_BUS_USER"] for n, s in doc["services"].items() if n != "zenoh"}
    for user in users:
        pw = (bus / "main" / "passwords" / user).read_text().strip()
        assert len(pw) >= 32
        assert pw not in (project / "docker-compose.yml").read_text()  # never in the compose file
        assert pw not in (project / "site" / "site.yaml").read_text()
    conf = _router(project)
    assert conf["access_control"]["default_permission"] == "deny"
    subjects = {u for s in conf["access_control"]["subjects"] for u in s.get("usernames", [])}
    assert users <= subjects
    assert conf["transport"]["auth"]["usrpwd"]["dictionary_file"] == "/etc/zenoh/usrpwd.txt"
    dictionary = dict(line.split(":", 1) for line in (bus / "main" / "router" / "usrpwd.txt").read_text().split())
    assert all(dictionary[u] == (bus / "main" / "passwords" / u).read_text().strip() for u in users)
    # on the host only the owner reaches them (bus/ is 0700); the files the containers mount are readable there
    assert stat.S_IMODE(bus.stat().st_mode) == 0o700
    assert stat.S_IMODE((bus / "main" / "passwords" / "alarm").stat().st_mode) == 0o644
    assert stat.S_IMODE((bus / "main" / "router" / "usrpwd.txt").stat().st_mode) == 0o644


def test_a_second_run_keeps_the_passwords_and_a_new_camera_gets_its_own_user_and_rights(tmp_path, capsys, monkeypatch):
    project = _project(tmp_path)
    assert _compose(capsys, monkeypatch, project)[0] == 0
    bus = project / "deploy" / "bus" / "main"
    before = {f.name: f.read_text() for f in (bus / "passwords").iterdir()}
    data = example_data()
    data["rooms"][1]["cameras"].append({**data["rooms"][1]["cameras"][1], "id": "cam3"})
    _project(tmp_path, data)
    rc, err = _compose(capsys, monkeypatch, project)
    assert rc == 0, err
    after = {f.name: f.read_text() for f in (bus / "passwords").iterdir()}
    assert set(after) - set(before) == {"capture.bedroom.cam3"}
    assert all(after[u] == pw for u, pw in before.items())
    conf = _router(project)
    rules = {r["id"]: r for r in conf["access_control"]["rules"]}
    assert rules["capture.bedroom.cam3: put"]["key_exprs"][0] == "eldercare/grandma-flat/bedroom/cam/cam3/masks"
    doc = yaml.safe_load((project / "docker-compose.yml").read_text())
    assert doc["services"]["capture-bedroom-cam3"]["environment"]["ELDERCARE_BUS_USER"] == "capture.bedroom.cam3"


def test_a_box_of_several_needs_the_secrets_of_all_boxes_made_at_once(tmp_path, capsys, monkeypatch):
    project = _project(tmp_path)
    rc, err = _compose(capsys, monkeypatch, project, "--rooms", "bedroom", "--no-site-services", "--box", "bedroom")
    assert rc == 2 and "deploy/bus/bedroom/passwords/capture.bedroom.cam1" in err and "eldercare deploy bus-secrets" in err
    assert not (project / "docker-compose.yml").exists()
    rc = main(["deploy", "bus-secrets", "site/site.yaml", "--out", "deploy/bus", "--box", "main=living,site", "--box", "bedroom=bedroom"])
    assert rc == 0
    hub = _router(project)
    rc, err = _compose(capsys, monkeypatch, project, "--rooms", "bedroom", "--no-site-services", "--box", "bedroom", "--publish-router", "7448")
    assert rc == 0, err
    doc = yaml.safe_load((project / "docker-compose.yml").read_text())
    assert doc["services"]["zenoh"]["volumes"] == ["./deploy/bus/bedroom/router:/etc/zenoh:ro"]
    assert doc["secrets"]["bus-tracker.bedroom"] == {"file": "./deploy/bus/bedroom/passwords/tracker.bedroom"}
    # the hub's compose run (only the living room there) does not regenerate main's linked configuration
    rc, err = _compose(capsys, monkeypatch, project, "--rooms", "living")
    assert rc == 0, err
    assert _router(project) == hub


def test_router_config_without_no_bus_auth_is_refused(tmp_path, capsys, monkeypatch):
    project = _project(tmp_path)
    rc, err = _compose(capsys, monkeypatch, project, "--router-config", "deploy/zenoh/router-tls.json5")
    assert rc == 2 and "--no-bus-auth" in err
    rc, err = _compose(capsys, monkeypatch, project, "--no-bus-auth", "--router-config", "deploy/zenoh/router-tls.json5")
    assert rc == 0, err
    assert not (project / "deploy" / "bus").exists()
