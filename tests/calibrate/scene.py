"""The installation the calibration tests simulate: the fall-forward room (6 x 4 m, four corner
cameras), a printed chessboard, nine ArUco markers of 20 cm taped to the floor."""
from __future__ import annotations

import copy

import cv2

from services.calibrate import synth
from services.calibrate.boards import Board
from services.calibrate.markers import MarkerSet, markers_from_dict
from services.common.camera import Camera
from services.sim.world import Simulation

SCENARIO = "fall-forward"
SIZE = (1280, 960)  # the cameras' full resolution, at which the installer captures; processing is 320 x 240
BOARD = "chessboard:9x6:0.025"
BOARD_VIEWS = 8
FLOOR = [(1.3, 0.9), (2.2, 0.5), (4.7, 0.9), (1.3, 2.0), (3.0, 2.0), (4.7, 2.0), (1.3, 2.8), (3.0, 3.3), (4.7, 3.1)]
MARKERS_DOC = {"aruco": {"dictionary": "DICT_4X4_50", "size": 0.2,
                         "markers": [{"id": i, "center": [x, y, 0.0], "yaw": 20 * i} for i, (x, y) in enumerate(FLOOR)]}}


def markers_doc(moved: dict[int, tuple[float, float]] | None = None) -> dict:
    """The markers file; ``moved``: marker id -> (dx, dy), a tape-measure mistake in its centre."""
    doc = copy.deepcopy(MARKERS_DOC)
    for m in doc["aruco"]["markers"]:
        if moved and m["id"] in moved:
            m["center"] = [m["center"][0] + moved[m["id"]][0], m["center"][1] + moved[m["id"]][1], 0.0]
    return doc


def true_markers() -> MarkerSet:
    return markers_from_dict(MARKERS_DOC, "<test markers>")


def true_camera(sim: Simulation, camera_id: str) -> Camera:
    """The ground truth at the capture resolution."""
    return sim.camera(camera_id).scaled(*SIZE)


def write_captures(sim: Simulation, camera_id: str, folder) -> None:
    """What the installer records with one camera: board images in folder/<cam>-board/, a floor picture."""
    cam = true_camera(sim, camera_id)
    board_dir = folder / f"{camera_id}-board"
    board_dir.mkdir(parents=True, exist_ok=True)
    for i, img in enumerate(synth.board_views(cam, Board.parse(BOARD), BOARD_VIEWS, seed=sim.camera_ids.index(camera_id))):
        cv2.imwrite(str(board_dir / f"view{i:02d}.png"), img)
    cv2.imwrite(str(folder / f"{camera_id}-floor.png"), synth.floor_view(cam, true_markers(), sim.scenario, seed=11))


def site_text(sim: Simulation) -> str:
    """The installer's site file before calibration: cameras with sources, no calibrations yet."""
    X, Y, Z = sim.scenario.room.size
    cams = "\n".join(f"      - id: {c}   # {c} in its corner\n        source: sim://{SCENARIO}#{c}\n        resolution: [320, 240]"
                     for c in sim.camera_ids)
    return (f"# Anna's flat\nsite: home\nrooms:\n  - id: living   # the living room\n"
            f"    bounds: {{min: [0, 0, 0], max: [{X}, {Y}, {Z}]}}\n    cameras:\n{cams}\n"
            "rules:\n  fall: {dwell_s: 60}   # the paper's minute\n")
