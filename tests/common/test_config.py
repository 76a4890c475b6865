import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from services.cli import main
from services.common.config import ConfigError, load_site, site_from_dict

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "deploy" / "examples" / "site.yaml"


def example() -> dict:
    return yaml.safe_load(EXAMPLE.read_text())


def test_example_site_is_valid_and_loads_its_calibration_files():
    site = load_site(EXAMPLE)
    assert [r.id for r in site.rooms] == ["living", "bedroom"]
    cam = site.camera_model("living", "cam1")
    assert (cam.width, cam.height) == (320, 240)  # scaled to the processing resolution
    assert site.floor_height("living") == site.rules.fall.floor_height_m


def test_config_check_cli_accepts_the_example(capsys):
    assert main(["config", "check", str(EXAMPLE)]) == 0
    assert "OK" in capsys.readouterr().out


def test_config_check_warns_of_a_site_that_would_tell_nobody_of_a_fall(tmp_path, capsys):
    """Valid, but nobody would hear of a fall: no contacts, or falls (or rooms nobody watches) ignored.
    The check says so (and notify is not ready with such a site)."""
    assert "WARNING" not in (main(["config", "check", str(EXAMPLE)]), capsys.readouterr().out)[1]
    data = example()
    data["contacts"] = []
    data["escalation"] = {"policies": {"fall": {"mode": "ignore"}, "not_watching": {"mode": "ignore"}}}
    shutil.copytree(EXAMPLE.parent / "calibration", tmp_path / "calibration")
    lonely = tmp_path / "site.yaml"
    lonely.write_text(yaml.safe_dump(data))
    assert main(["config", "check", str(lonely)]) == 0
    out = capsys.readouterr().out
    assert "WARNING contacts: none, so nobody would be told of a fall" in out
    assert "WARNING escalation.policies.fall.mode is ignore, so nobody would be told of a fall" in out
    assert "WARNING escalation.policies.not_watching.mode is ignore, so nobody would be told of a room nobody watches" in out
    assert load_site(lonely).untold() and not load_site(EXAMPLE).untold()


def test_three_mistakes_are_all_reported_with_their_paths(tmp_path, capsys):
    data = example()
    data["rooms"][1]["cameras"][0]["calibration"]["K"] = [[1, 0], [0, 1]]
    data["rooms"][0]["cameras"][1]["fps"] = -3
    data["contacts"][0]["phne"] = "+34600111222"
    bad = tmp_path / "site.yaml"
    bad.write_text(yaml.safe_dump(data))
    assert main(["config", "check", str(bad)]) == 1
    out = capsys.readouterr().out
    assert "rooms[1].cameras[0].calibration.K: expected a 3x3 matrix" in out
    assert "rooms[0].cameras[1].fps: Input should be greater than 0" in out
    assert "contacts[0].phne: unknown key" in out
    assert "3 error(s)" in out


def test_config_check_runs_as_a_command():
    proc = subprocess.run([sys.executable, "-m", "services.cli", "config", "check", str(EXAMPLE)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize(
    "mutate, expected",
    [
        (lambda d: d["rooms"][0]["cameras"][0]["calibration"].update(file="nope.yaml"), "rooms[0].cameras[0].calibration: calibration file not found"),
        (lambda d: d["rooms"][0]["cameras"][0].update(id="cam/1"), "rooms[0].cameras[0].id: String should match pattern"),
        (lambda d: d["rooms"][0]["cameras"].append(dict(d["rooms"][0]["cameras"][0])), "rooms[0]: camera ids must be unique in a room (repeated: cam1)"),
        (lambda d: d["rooms"][0]["bounds"].update(max=[5, 4, -1]), "rooms[0].bounds: min must be below max on every axis"),
        (lambda d: d["bus"].update(connect=["127.0.0.1:7447"]), "bus.connect: '127.0.0.1:7447' is not a Zenoh endpoint"),
        (lambda d: d["rooms"][1]["cameras"][1]["calibration"].pop("rvec"), "inline calibration needs K, rvec, tvec and image_size (missing: rvec)"),
        (lambda d: d["contacts"][0].update(phone="600111222"), "contacts[0].phone: expected an E.164 number"),
        (lambda d: d["rooms"][0]["zones"][1].update(active=["23:00"]), "rooms[0].zones[1].active"),
        (lambda d: d.pop("rooms"), "rooms: required key is missing"),
        # a camera that would go offline at every lighting change: one re-learning counted as a room it cannot learn
        (lambda d: d["rooms"][0]["cameras"][0].update(capture={"learn_max_s": 8}),
         "rooms[0].cameras[0]: capture.learn_max_s (8 s) must be at least one re-learning of the background at 15 fps, "
         "bootstrap_s + learn_steady_s + 9 frames (2 + 10 + 0.6 = 12.6 s)"),
        # ... which takes longer at a low frame rate (each of the bootstrap's samples waits for a frame)
        (lambda d: d["rooms"][0]["cameras"][0].update(fps=1.5, capture={"learn_max_s": 15}), "at 1.5 fps, bootstrap_s + learn_steady_s + 9 frames (2 + 10 + 6 = 18 s)"),
    ],
)
def test_each_mistake_names_its_path(mutate, expected):
    data = example()
    mutate(data)
    with pytest.raises(ConfigError) as exc:
        site_from_dict(data, base_dir=EXAMPLE.parent)
    assert any(expected in e for e in exc.value.errors), exc.value.errors


def test_yaml_syntax_error_gives_line_and_column(tmp_path):
    bad = tmp_path / "site.yaml"
    bad.write_text("site: x\nrooms: [\n  - id: a\n")
    with pytest.raises(ConfigError) as exc:
        load_site(bad)
    assert "YAML syntax error at line" in exc.value.errors[0]


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_site(tmp_path / "nope.yaml")


def test_schema_is_json_and_forbids_unknown_keys(capsys):
    assert main(["config", "schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema["additionalProperties"] is False
    assert "rooms" in schema["properties"]


def test_secrets_are_not_part_of_the_site_file():
    data = example()
    data["notify"]["twilio_auth_token"] = "secret"
    with pytest.raises(ConfigError) as exc:
        site_from_dict(data, base_dir=EXAMPLE.parent)
    assert exc.value.errors == ["notify.twilio_auth_token: unknown key (check the spelling; see `eldercare config schema`)"]
