"""``eldercare deploy compose``: the compose document of a site."""
from __future__ import annotations

import copy
import os
from pathlib import Path

import pytest
import yaml

from services.cli import build_parser, main
from services.common.secrets import NAMES
from services.deploy.compose import DEFAULT_IMAGE, ComposeError

from .spec import CHECKED_IN, EXAMPLE_DIR, ROOT, compose_of, example_data, problems


def _generate(capsys, monkeypatch, *args: str) -> tuple[int, str, str]:
    monkeypatch.chdir(ROOT)
    rc = main(["deploy", "compose", *args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def _flag(cmd: list[str], name: str) -> str:
    return cmd[cmd.index(name) + 1]


def test_checked_in_compose_file_is_the_example_sites_output(capsys, monkeypatch):
    rc, out, _ = _generate(capsys, monkeypatch, "deploy/examples/site.yaml")
    assert rc == 0
    assert out == CHECKED_IN.read_text(), "docker-compose.yml is stale: run `eldercare deploy compose deploy/examples/site.yaml > docker-compose.yml`"


def test_checked_in_compose_file_follows_the_compose_specification():
    assert problems(yaml.safe_load(CHECKED_IN.read_text())) == []


@pytest.mark.parametrize("opts", [
    {"secrets": "files"},
    {"rooms": ("bedroom",), "site_services": False, "box": "bedroom", "publish_router": (7448,)},
    {"rooms": ("living",), "image": "registry.example.org/eldercare:0.1.0"},
    {"bus_dir": None, "router_config": "deploy/zenoh/router-tls.json5"},
], ids=["docker-secrets", "linked-box-without-alarm", "one-room-own-image", "no-bus-auth"])
def test_every_variant_follows_the_compose_specification(opts):
    assert problems(compose_of(example_data(), **opts)) == []


def test_specification_check_catches_a_misspelt_key_and_a_bad_duration():
    doc = compose_of(example_data())
    doc["services"]["alarm"]["restrat"] = "always"
    doc["services"]["notify"]["healthcheck"]["interval"] = "fifteen seconds"
    found = problems(doc)
    assert any(p.startswith("services/alarm:") and "restrat" in p for p in found)
    assert any(p.startswith("services/notify/healthcheck/interval") for p in found)


def test_router_one_capture_per_camera_one_tracker_per_room_alarm_and_notify():
    names = list(compose_of(example_data())["services"])
    assert names == ["zenoh", "capture-living-cam1", "capture-living-cam2", "capture-living-cam3", "capture-living-cam4",
                     "capture-bedroom-cam1", "capture-bedroom-cam2", "tracker-living", "tracker-bedroom", "alarm", "notify"]


def test_adding_a_camera_adds_one_capture_service_and_moves_later_ports():
    data = example_data()
    before = compose_of(data)["services"]
    data["rooms"][0]["cameras"].append({**copy.deepcopy(data["rooms"][0]["cameras"][1]), "id": "cam5"})
    after = compose_of(data)["services"]
    assert set(after) - set(before) == {"capture-living-cam5"}
    assert set(before) <= set(after)
    # instance i of capture listens on services.capture.port + i across the site (cameras in site order)
    ports = [int(_flag(s["command"], "--port")) for n, s in after.items() if n.startswith("capture-")]
    assert ports == list(range(8100, 8100 + 7))


def test_adding_a_room_adds_its_tracker_and_captures():
    data = example_data()
    kitchen = {"id": "kitchen", "bounds": {"min": [0, 0, 0], "max": [3, 3, 2.5]},
               "cameras": [{**copy.deepcopy(data["rooms"][1]["cameras"][1]), "id": "north"},
                           {**copy.deepcopy(data["rooms"][1]["cameras"][1]), "id": "south"}]}
    before = compose_of(data)["services"]
    data["rooms"].append(kitchen)
    after = compose_of(data)["services"]
    assert set(after) - set(before) == {"capture-kitchen-north", "capture-kitchen-south", "tracker-kitchen"}
    tracker = after["tracker-kitchen"]["command"]
    assert tracker[:5] == ["tracker", "--site", "/config/site.yaml", "--room", "kitchen"]
    assert _flag(tracker, "--port") == "8202"


def test_every_command_parses_with_the_eldercare_cli_and_runs_a_service():
    parser = build_parser()
    for name, svc in compose_of(example_data())["services"].items():
        if name == "zenoh":
            continue
        args = parser.parse_args(svc["command"])  # exits (SystemExit) on a flag the CLI lacks
        assert args.command == name.split("-")[0]
        assert args.site == "/config/site.yaml" and args.host == "0.0.0.0"


def test_healthcheck_asks_readyz_on_the_services_own_port_and_the_router_its_bus_port():
    for name, svc in compose_of(example_data())["services"].items():
        test = svc["healthcheck"]["test"]
        assert test[:3] == ["CMD", "python", "-c"]
        if name == "zenoh":
            assert 'create_connection(("127.0.0.1", 7447)' in test[3]  # tcp/zenoh:7447 of bus.connect
        else:
            assert f"http://127.0.0.1:{_flag(svc['command'], '--port')}/readyz" in test[3]


def test_services_restart_wait_for_the_router_and_mount_the_site_read_only():
    services = compose_of(example_data())["services"]
    assert services["zenoh"]["image"] == DEFAULT_IMAGE  # the router is `eldercare router` of the one image
    assert services["zenoh"]["command"] == ["router", "--config", "/etc/zenoh/router.json5"]
    assert services["zenoh"]["volumes"] == ["./deploy/bus/main/router:/etc/zenoh:ro"]
    for name, svc in services.items():
        assert svc["restart"] == "unless-stopped"
        if name != "zenoh":
            assert svc["depends_on"] == {"zenoh": {"condition": "service_started"}}
            assert "./deploy/examples:/config:ro" in svc["volumes"]


def test_every_containers_logs_are_bounded():
    """A flood of bad messages logs a warning each: Docker's logs must not fill the disk the alarm store writes to."""
    for name, svc in compose_of(example_data())["services"].items():
        assert svc["logging"] == {"driver": "json-file", "options": {"max-size": "10m", "max-file": "3"}}, name


def test_databases_live_in_named_volumes_and_only_alarm_and_notify_are_published():
    doc = compose_of(example_data())
    assert doc["volumes"] == {"alarm-data": {}, "notify-data": {}}
    for name in ("alarm", "notify"):
        svc = doc["services"][name]
        assert f"{name}-data:/data" in svc["volumes"] and _flag(svc["command"], "--data-dir") == "/data"
    published = {n: s["ports"] for n, s in doc["services"].items() if "ports" in s}
    assert published == {"alarm": ["8300:8300"], "notify": ["8400:8400"]}


def test_secrets_reach_only_alarm_and_notify_from_the_env_file_or_docker_secrets():
    env = compose_of(example_data())
    assert {n for n, s in env["services"].items() if "env_file" in s} == {"alarm", "notify"}
    assert env["services"]["notify"]["env_file"] == ["./deploy/secrets.env"]
    files = compose_of(example_data(), secrets="files")
    app = {n: s for n, s in files["secrets"].items() if not n.startswith("bus-")}
    assert set(app) == set(NAMES)
    assert all(s["file"] == f"./deploy/secrets/{n}" for n, s in app.items())

    def app_secrets(svc: dict) -> list:
        return [s for s in svc.get("secrets", []) if isinstance(s, str)]
    assert app_secrets(files["services"]["alarm"]) == ["api_token"]
    assert set(app_secrets(files["services"]["notify"])) <= set(NAMES)
    assert not any(app_secrets(s) or "env_file" in s for n, s in files["services"].items() if n not in ("alarm", "notify"))


@pytest.mark.parametrize("secrets", ["env", "files"])
def test_every_service_has_its_own_bus_user_and_only_its_own_password(secrets):
    doc = compose_of(example_data(), secrets=secrets)
    users = {}
    for name, svc in doc["services"].items():
        if name == "zenoh":
            assert svc["command"] == ["router", "--config", "/etc/zenoh/router.json5"]
            assert svc["volumes"] == ["./deploy/bus/main/router:/etc/zenoh:ro"]
            assert "secrets" not in svc and "ELDERCARE_BUS_USER" not in svc["environment"]
            continue
        user = svc["environment"]["ELDERCARE_BUS_USER"]
        bus = [s for s in svc["secrets"] if isinstance(s, dict)]
        assert bus == [{"source": f"bus-{user}", "target": "bus_password"}], name
        assert doc["secrets"][f"bus-{user}"] == {"file": f"./deploy/bus/main/passwords/{user}"}
        users[name] = user
    assert users["capture-living-cam2"] == "capture.living.cam2" and users["tracker-bedroom"] == "tracker.bedroom"
    assert users["alarm"] == "alarm" and users["notify"] == "notify"
    assert len(set(users.values())) == len(users)  # nobody shares a user


def test_without_bus_auth_the_router_runs_the_given_configuration_and_nobody_has_a_bus_user():
    doc = compose_of(example_data(), bus_dir=None, router_config="deploy/zenoh/router-tls.json5")
    assert doc["services"]["zenoh"]["command"] == ["router", "--config", "/etc/zenoh/router-tls.json5"]
    assert not any("ELDERCARE_BUS_USER" in s["environment"] for s in doc["services"].values())
    assert not any(n.startswith("bus-") for n in doc.get("secrets", {}))


def test_a_usb_camera_gets_its_device_and_the_video_group():
    services = compose_of(example_data())["services"]
    assert services["capture-bedroom-cam1"]["devices"] == ["/dev/video0:/dev/video0"]
    assert services["capture-bedroom-cam1"]["group_add"] == ["video"]
    assert "devices" not in services["capture-living-cam1"]


def test_boxes_of_one_site_split_its_rooms_and_only_one_runs_alarm_and_notify():
    data = example_data()
    main_box = compose_of(data, rooms=("living",))["services"]
    other = compose_of(data, rooms=("bedroom",), site_services=False, box="bedroom", publish_router=(7448,))["services"]
    every = compose_of(data)["services"]
    assert set(main_box) | set(other) == set(every) and set(main_box) & set(other) == {"zenoh"}
    assert "alarm" not in other and "alarm" in main_box
    assert other["zenoh"]["volumes"] == ["./deploy/bus/bedroom/router:/etc/zenoh:ro"]
    assert other["zenoh"]["ports"] == ["7448:7448"]
    # a box keeps its ports: a camera's port is its index in the whole site
    assert _flag(other["capture-bedroom-cam1"]["command"], "--port") == _flag(every["capture-bedroom-cam1"]["command"], "--port")


@pytest.mark.parametrize("change, where", [
    (lambda d: d["bus"].update(connect=["tcp/127.0.0.1:7447"]), "bus.connect"),
    (lambda d: d["bus"].update(mode="peer"), "bus.mode"),
    (lambda d: d["rooms"].extend([
        {"id": "a-b", "bounds": {"min": [0, 0, 0], "max": [2, 2, 2]}, "cameras": [{**d["rooms"][1]["cameras"][1], "id": "c"}]},
        {"id": "a", "bounds": {"min": [0, 0, 0], "max": [2, 2, 2]}, "cameras": [{**d["rooms"][1]["cameras"][1], "id": "b-c"}]}]),
     "capture-a-b-c"),
    (lambda d: d["services"]["tracker"].update(port=8300), "port 8300"),
], ids=["router-not-named", "peer-mode", "name-collision", "port-clash"])
def test_a_site_that_cannot_run_under_compose_is_refused_with_the_reason(change, where):
    data = example_data()
    change(data)
    with pytest.raises(ComposeError) as err:
        compose_of(data)
    assert any(where in p for p in err.value.problems), err.value.problems


def test_cli_refuses_an_unknown_room_and_exits_2(capsys, monkeypatch):
    rc, out, err = _generate(capsys, monkeypatch, "deploy/examples/site.yaml", "--rooms", "kitchen")
    assert rc == 2 and out == ""
    assert "--rooms: no room 'kitchen'" in err and "living, bedroom" in err


def test_cli_warns_when_notify_cannot_reach_the_alarm_service(tmp_path, capsys, monkeypatch):
    _, _, err = _generate(capsys, monkeypatch, "deploy/examples/site.yaml")
    assert "notify.alarm_api_url" not in err  # the example sets it
    data = example_data()
    del data["notify"]["alarm_api_url"]
    for room in data["rooms"]:
        for cam in room["cameras"]:
            if "file" in cam["calibration"]:
                cam["calibration"]["file"] = str(EXAMPLE_DIR / cam["calibration"]["file"])
    site = tmp_path / "site" / "site.yaml"
    site.parent.mkdir()
    site.write_text(yaml.safe_dump(data))
    _, _, err = _generate(capsys, monkeypatch, str(site))
    assert "notify.alarm_api_url" in err and "http://alarm:8300" in err


def test_cli_warns_when_secrets_would_be_mounted_with_the_site(tmp_path, capsys, monkeypatch):
    data = example_data()
    for room in data["rooms"]:
        for cam in room["cameras"]:
            if "file" in cam["calibration"]:
                cam["calibration"]["file"] = str(EXAMPLE_DIR / cam["calibration"]["file"])
    out = str(tmp_path / "docker-compose.yml")
    for where, warned in (("deploy/site/site.yaml", False), ("deploy/site.yaml", True), ("site.yaml", True)):
        site = tmp_path / where
        site.parent.mkdir(parents=True, exist_ok=True)
        site.write_text(yaml.safe_dump(data))
        rc, _, err = _generate(capsys, monkeypatch, str(site), "--out", out, "--no-bus-auth")
        assert rc == 0
        assert ("deploy/secrets.env is inside the site's directory" in err) == warned, (where, err)
        # with bus authentication the passwords would be mounted into every container: refused, not warned
        rc, _, err = _generate(capsys, monkeypatch, str(site), "--out", out)
        assert (rc == 2 and "--bus-secrets" in err and "every service could read every password" in err) == warned, (where, err)


def test_out_file_paths_are_relative_to_its_directory(tmp_path, capsys, monkeypatch):
    out = tmp_path / "box" / "docker-compose.yml"
    out.parent.mkdir()
    rc, _, _ = _generate(capsys, monkeypatch, "deploy/examples/site.yaml", "--out", str(out))
    assert rc == 0
    doc = yaml.safe_load(out.read_text())
    source = doc["services"]["tracker-living"]["volumes"][0].rsplit(":", 2)[0]
    assert (out.parent / source).resolve() == EXAMPLE_DIR.resolve()
    assert problems(doc) == []


def test_every_container_runs_the_one_image_read_only_without_privileges():
    for name, svc in compose_of(example_data())["services"].items():
        assert svc["image"] == DEFAULT_IMAGE and svc["build"] == {"context": ".", "dockerfile": "deploy/Dockerfile"}, name
        assert svc["read_only"] is True and svc["cap_drop"] == ["ALL"], name
        assert svc["security_opt"] == ["no-new-privileges:true"], name


def test_published_ports_can_be_bound_to_one_host_address():
    doc = compose_of(example_data(), publish_address="127.0.0.1", publish_router=(7448,))
    published = {n: s["ports"] for n, s in doc["services"].items() if "ports" in s}
    assert published == {"zenoh": ["127.0.0.1:7448:7448"], "alarm": ["127.0.0.1:8300:8300"], "notify": ["127.0.0.1:8400:8400"]}
    assert problems(doc) == []


def test_site_file_path_is_in_the_services_command(tmp_path, capsys, monkeypatch):
    renamed = tmp_path / "flat.yaml"
    renamed.write_text((EXAMPLE_DIR / "site.yaml").read_text().replace("file: calibration/", f"file: {EXAMPLE_DIR}/calibration/"))
    rc, out, _ = _generate(capsys, monkeypatch, os.path.relpath(renamed, ROOT))
    assert rc == 0
    alarm = yaml.safe_load(out)["services"]["alarm"]
    assert alarm["command"][:3] == ["alarm", "--site", "/config/flat.yaml"]
    assert Path(alarm["volumes"][0].split(":")[0]).resolve() == tmp_path.resolve()
