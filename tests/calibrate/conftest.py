import shutil
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import yaml

from services.cli import main
from services.sim.world import Simulation

from .scene import BOARD, SCENARIO, markers_doc, site_text, write_captures


@pytest.fixture(scope="session")
def sim() -> Simulation:
    return Simulation(SCENARIO)


@pytest.fixture(scope="session")
def captures(tmp_path_factory, sim) -> Path:
    """The installer's captures of every camera (board images, a floor picture), as files."""
    folder = tmp_path_factory.mktemp("captures")
    for c in sim.camera_ids:
        write_captures(sim, c, folder)
    return folder


@dataclass
class Installation:
    folder: Path
    site: Path
    markers: Path
    report: Path
    codes: list = field(default_factory=list)  # (command, exit code)


@pytest.fixture(scope="session")
def installed(tmp_path_factory, captures, sim) -> Installation:
    """The installer's session through the CLI: intrinsics and extrinsics of every camera (the
    first one with --keep-images), writing the site file, then the room's report."""
    folder = tmp_path_factory.mktemp("install")
    shutil.copytree(captures, folder, dirs_exist_ok=True)
    inst = Installation(folder, folder / "site.yaml", folder / "markers.yaml", folder / "report")
    inst.site.write_text(site_text(sim))
    inst.markers.write_text(yaml.safe_dump(markers_doc(), sort_keys=False))
    for i, c in enumerate(sim.camera_ids):
        keep = ["--keep-images"] if i == 0 else []
        cmd = ["calibrate", "intrinsics", "--board", BOARD, "--out", str(folder / f"{c}.yaml"), "--quiet",
               str(folder / f"{c}-board")] + keep
        inst.codes.append((cmd, main(cmd)))
        cmd = ["calibrate", "extrinsics", str(inst.site), str(folder / f"{c}-floor.png"), "--room", "living", "--camera", c,
               "--intrinsics", str(folder / f"{c}.yaml"), "--markers", str(inst.markers)] + keep
        inst.codes.append((cmd, main(cmd)))
    cmd = ["calibrate", "report", str(inst.site), "--out", str(inst.report)]
    inst.codes.append((cmd, main(cmd)))
    return inst
