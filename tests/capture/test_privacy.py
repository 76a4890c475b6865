"""Privacy audit: everything a real ``eldercare capture`` process puts on the bus during a
simulated scenario, read raw through a real router, checked against the rule: binary masks and
coarse statistics only, nothing a frame could be rebuilt from.

Twice: on the router of a deployment (bus users and access control: the audit listens as every
user allowed to hear the camera, its room's tracker and the operator) and on an open router
(``--no-bus-auth``), where the audit hears every key of the site, so a message the access control
would have dropped is still caught."""
import json
import time
import zlib

import cv2
import pytest
import yaml
import zenoh

from helpers.inproc import wait_until
from helpers.procs import Router, eldercare, free_port, stop
from services.capture.background import MAX_GHOST_BOXES
from services.common import keys
from services.common.bus import Bus, zenoh_config
from services.common.config.site import BusConfig
from services.common.messages import _HEAD, decode
from services.common.schema import HIST_LEN, ColourModels
from services.sim.world import Simulation
from services.sim.scenario import load_scenario

ALLOWED = {"masks", "camera-state", "status"}


def blobs_of(payload: bytes) -> tuple[dict, list[bytes]]:
    _, _, hlen = _HEAD.unpack_from(payload)
    header = json.loads(payload[_HEAD.size:_HEAD.size + hlen])
    pos, blobs = _HEAD.size + hlen, []
    for size in header["blobs"]:
        blobs.append(payload[pos:pos + size])
        pos += size
    return header, blobs


def longest_list(value) -> int:
    if isinstance(value, dict):
        return max((longest_list(v) for v in value.values()), default=0)
    if isinstance(value, list):
        return max([len(value), *(longest_list(v) for v in value)])
    return 0


def smallest_jpeg_of_the_scenario() -> int:
    sim = Simulation(load_scenario("walk"), seed=0)
    sizes = [len(cv2.imencode(".jpg", sim.render("cam1", i).image, [cv2.IMWRITE_JPEG_QUALITY, 75])[1]) for i in range(0, 150, 15)]
    return min(sizes)


@pytest.mark.parametrize("secured", [True, False], ids=["access-control", "open-router"])
def test_capture_publishes_only_binary_masks_and_coarse_statistics(router, make_site, tmp_path, secured):
    site, path = make_site("sim://walk?seed=0#cam1", realtime=True)
    seen: list[tuple[str, bytes]] = []
    record = lambda s: seen.append((str(s.key_expr), s.payload.to_bytes()))  # noqa: E731
    open_router = None
    if secured:
        heard = {"tracker.living": (keys.all_masks("test", "living"), keys.all_camera_states("test", "living")),
                 "operator": (keys.all_status("test"),)}
        sessions = [zenoh.open(zenoh_config(router.bus_config(user))) for user in heard]
        subs = [z.declare_subscriber(k, record) for z, user in zip(sessions, heard) for k in heard[user]]
        tracker = Bus(router.bus_config("tracker.living"), "fake-tracker").open()
    else:
        router.stop()
        open_router = Router(router.port)
        open_router.start()
        data = yaml.safe_load(path.read_text())
        data["bus"] = {"mode": "client", "connect": [router.endpoint]}
        path.write_text(yaml.safe_dump(data))
        sessions = [zenoh.open(zenoh_config(BusConfig(mode="client", connect=[router.endpoint])))]
        subs = [sessions[0].declare_subscriber(keys.everything("test"), record)]
        tracker = Bus(BusConfig(mode="client", connect=[router.endpoint]), "fake-tracker").open()
    port = free_port()
    proc = eldercare("capture", "--site", str(path), "--room", "living", "--camera", "cam1", "--port", str(port))
    try:
        wait_until(lambda: sum(1 for k, _ in seen if k.endswith("/masks")) > 10, timeout=30)
        # what the tracker sends back: a race's colour model with its ROI, so colour masks flow too
        for _ in range(20):
            tracker.publish(keys.colour_models("test", "living"), ColourModels(room="living", races=[
                {"race": 7, "boxes": [[100, 130, 60, 255, 40, 255]], "roi": {"cam1": [0, 0, 320, 240]}},
                {"race": 8, "boxes": [[0, 179, 0, 60, 120, 255]], "roi": {"cam1": [100, 50, 200, 200]}}]))
            time.sleep(0.25)
        wait_until(lambda: any(k.endswith("/status/capture/living.cam1") for k, _ in seen), timeout=10)
    finally:
        stop(proc)
        for sub in subs:
            sub.undeclare()
        for z in sessions:
            z.close()
        tracker.close()
        if open_router is not None:
            open_router.stop()
    out = proc.stdout.read()
    assert "Traceback" not in out, out

    jpeg = smallest_jpeg_of_the_scenario()
    kinds, colour_frames = {}, 0
    for key, payload in seen:
        msg = decode(payload)
        if msg.KIND == "colour-models":  # the fake tracker's own messages
            continue
        kinds[msg.KIND] = kinds.get(msg.KIND, 0) + 1
        assert msg.KIND in ALLOWED, f"{key}: capture published a {msg.KIND!r} message"
        header, blobs = blobs_of(payload)
        if msg.KIND == "masks":
            w, h = msg.width, msg.height
            bits = (w * h + 7) // 8
            # every blob, decompressed, is exactly a bit mask or the uint16 histogram table: no 8-bit image fits in it
            assert len(zlib.decompress(msg.motion)) == bits
            if msg.races:
                assert len(zlib.decompress(msg.colour)) == (len(msg.races) * w * h + 7) // 8
                colour_frames += 1
            if msg.hist_cells:
                assert len(zlib.decompress(msg.hist)) == len(msg.hist_cells) * HIST_LEN * 2
            assert len(msg.race_hist) in (0, len(msg.races)) and all(len(r) == HIST_LEN for r in msg.race_hist)
            # healed ghosts: a few boxes of four numbers inside the image, no pixels
            assert len(msg.ghosts) <= MAX_GHOST_BOXES and all(len(b) == 4 and b[2] <= w and b[3] <= h for b in msg.ghosts)
            assert all(isinstance(r, int) for r in msg.room_colours)  # race numbers, no more
            assert len(blobs) == 3 and sum(len(b) for b in blobs) == len(msg.motion) + len(msg.hist) + len(msg.colour)
            frame = msg.to_frame()
            assert frame.motion.dtype == bool and all(m.dtype == bool for m in frame.colour.values())
            assert frame.cell_hist.shape[:2] == (6, 8)  # 8 x 6 cells of 40 x 40 pixels: coarse
            # two race masks + motion + histograms together stay far below one ordinary JPEG of the frame
            assert len(payload) < jpeg / 3, f"a masks message of {len(payload)} bytes is not far below a {jpeg}-byte JPEG"
        else:
            assert blobs == []  # state and status are JSON only
            assert len(json.dumps(header["body"])) < 8000
            assert longest_list(header["body"]) <= 64  # counters and reasons, no arrays of pixels
    assert kinds.get("masks", 0) > 20 and kinds.get("camera-state", 0) >= 1 and kinds.get("status", 0) >= 1
    assert colour_frames > 5


def test_the_debug_view_draws_masks_only_never_frame_pixels():
    """/masks.png is built from a MaskFrame alone: black, white motion and flat race colours."""
    import cv2
    import numpy as np

    from services.capture.service import render_masks
    from services.common.schema import HIST_LEN, MaskFrame

    rng = np.random.default_rng(0)
    motion = rng.random((240, 320)) > 0.9
    colour = {3: rng.random((240, 320)) > 0.8}
    png = render_masks(MaskFrame("cam1", 0.0, 1, motion, np.zeros((6, 8, HIST_LEN), np.uint16), colour), {3: "#12ab34"})
    img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
    colours = {tuple(int(c) for c in px) for px in np.unique(img.reshape(-1, 3), axis=0)}
    assert colours <= {(0, 0, 0), (255, 255, 255), (0x34, 0xab, 0x12)}


# Every place outside the simulator (whose job is to render and export scenes) where the code
# encodes or writes an image or a video, and why what it writes is no camera frame.  A new one
# must be reviewed against the privacy rule and added here; one that goes must leave the list.
IMAGE_WRITERS = {
    ("services/notify/maps.py", "draw_map"): "the MMS map: drawn from the room's config and the alarm's x-y",
    ("services/calibrate/cli.py", "_board"): "the calibration board to print: a generated pattern",
    ("services/calibrate/cli.py", "_markers_print"): "the ArUco marker pages to print: generated patterns",
    ("services/calibrate/report.py", "coverage_png"): "the coverage map: drawn from the calibrated geometry",
    ("services/capture/service.py", "render_masks"): "the /masks.png debug view: the published masks only (above)",
}


def test_no_service_writes_or_encodes_an_image_but_the_reviewed_ones():
    """Reads the source (ast): calls of cv2.imwrite, cv2.imencode or cv2.VideoWriter anywhere
    under services/ but services/sim/, named by file and enclosing function."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    found = {}
    for path in sorted((root / "services").rglob("*.py")):
        rel = path.relative_to(root).as_posix()
        if rel.startswith("services/sim/"):
            continue

        def visit(node, where):
            for child in ast.iter_child_nodes(node):
                inner = child.name if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)) else where
                if (isinstance(child, ast.Call) and isinstance(child.func, ast.Attribute)
                        and child.func.attr in {"imwrite", "imencode", "VideoWriter"}):
                    found[(rel, where)] = child.lineno
                visit(child, inner)

        visit(ast.parse(path.read_text(), rel), "<module>")
    assert set(found) == set(IMAGE_WRITERS), {"unreviewed": sorted(set(found) - set(IMAGE_WRITERS)),
                                               "gone": sorted(set(IMAGE_WRITERS) - set(found))}
