"""``eldercare calibrate …``: print a board and markers, intrinsics, extrinsics, the room's report.

Every error names what is wrong and where and exits 2 (bad input: files, specs, ids) or 1 (the
data does not allow a calibration: no board found, too few markers); never a traceback.
See docs/CALIBRATION.md.
"""
from __future__ import annotations

import difflib
import sys
from pathlib import Path

import cv2
import numpy as np

from . import CalibrateError

PROG = "eldercare calibrate"


def _guard(fn):
    def run(args) -> int:
        from ..common.camera import CalibrationError

        try:
            return int(fn(args) or 0)
        except CalibrateError as exc:
            print(f"{PROG} {args.calibrate_command}: {exc}", file=sys.stderr)
            return exc.code
        except CalibrationError as exc:
            print(f"{PROG} {args.calibrate_command}: {exc}", file=sys.stderr)
            return 2
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            print(f"{PROG} {args.calibrate_command}: {where}{exc.strerror or exc}", file=sys.stderr)
            return 2
        except cv2.error as exc:  # degenerate data OpenCV refuses (e.g. views that are all alike)
            print(f"{PROG} {args.calibrate_command}: OpenCV could not solve it: {(exc.err or str(exc)).strip()}", file=sys.stderr)
            return 1
    return run


def _deleted(captures, keep: bool) -> None:
    from .frames import delete_inputs

    if keep:
        print(f"kept {len(captures.files)} calibration file(s) (--keep-images); delete them when you are done")
        return
    gone = delete_inputs(captures)
    if gone:
        names = [str(p) for p in gone] if len(gone) <= 3 else sorted({f"{p.parent}/" for p in gone})
        print(f"deleted {len(gone)} calibration file(s) (give --keep-images to keep them): " + ", ".join(names))


# ------------------------------------------------------------------------------ printing
def _board(args) -> int:
    from .boards import Board

    board = Board.parse(args.board)
    px_per_square = round(board.square * args.dpi / 0.0254)
    img, _, _ = board.texture(px_per_square)
    if not cv2.imwrite(args.out, img):
        raise CalibrateError(f"{args.out}: cannot write the image (give a .png path in a folder that exists)", 2)
    w_mm, h_mm = img.shape[1] / args.dpi * 25.4, img.shape[0] / args.dpi * 25.4
    print(f"{args.out}: {board.spec}, {img.shape[1]}x{img.shape[0]} px = {w_mm:.0f} x {h_mm:.0f} mm at {args.dpi} dpi. "
          f"Print at 100 % (no 'fit to page'), glue it flat on card, measure a square: it must be {board.square * 1000:g} mm "
          "(otherwise give the measured size in --board)")
    return 0


def _markers_print(args) -> int:
    from .boards import aruco_dictionary
    from .markers import load_markers

    ms = load_markers(args.markers)
    if ms.aruco is None:
        raise CalibrateError(f"{args.markers}: no aruco markers to print", 2)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    ppm = args.dpi / 0.0254
    page_w, page_h = round(0.210 * ppm), round(0.297 * ppm)  # A4 portrait
    dictionary = aruco_dictionary(ms.aruco.dictionary)
    for m in ms.aruco.markers:
        size = m.size or ms.aruco.size
        side = round(size * ppm)
        if side > page_w - 40:
            raise CalibrateError(f"marker {m.id}: {size * 1000:.0f} mm does not fit on an A4 page; print it larger yourself", 2)
        page = np.full((page_h, page_w), 255, np.uint8)
        x0, y0 = (page_w - side) // 2, (page_h - side) // 2
        page[y0:y0 + side, x0:x0 + side] = cv2.aruco.generateImageMarker(dictionary, m.id, side, borderBits=1)
        scale = args.dpi / 300
        where = (f"centre {', '.join(f'{v:g}' for v in m.center)} m, yaw {m.yaw:g} deg" if m.center is not None else "corners measured")
        cv2.putText(page, "TOP (towards +y at yaw 0)", (x0, y0 - int(30 * scale)), cv2.FONT_HERSHEY_SIMPLEX, 1.2 * scale, 0, max(1, int(2 * scale)))
        cv2.putText(page, f"id {m.id}  {ms.aruco.dictionary}  {size * 1000:g} mm  {where}", (x0, y0 + side + int(60 * scale)),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.9 * scale, 0, max(1, int(2 * scale)))
        path = out / f"marker-{m.id}.png"
        if not cv2.imwrite(str(path), page):
            raise CalibrateError(f"{path}: cannot write the image", 2)
    print(f"{len(ms.aruco.markers)} A4 page(s) in {out}/ at {args.dpi} dpi: print at 100 %, check that the black square "
          f"measures {ms.aruco.size * 1000:g} mm")
    return 0


# ------------------------------------------------------------------------------ intrinsics
def _intrinsics(args) -> int:
    from .boards import Board
    from .frames import read_captures
    from .intrinsics import calibrate_intrinsics
    from .report import THRESHOLDS

    board = Board.parse(args.board)
    caps = read_captures(args.inputs, max_frames=args.max_views)
    res = calibrate_intrinsics(caps.frames, board, k3=args.k3, max_view_px=args.max_view_px)
    if not args.quiet:
        for v in res.views:
            rms = "" if v.rms_px is None else f"{v.rms_px:.3f} px"
            print(f"  {v.name:30s} {v.status:9s} {v.corners:4d} corners {rms:>10s} {v.reason}")
    res.save(args.out)
    K, d = res.camera.K, res.camera.dist
    print(f"{args.out}: {res.camera.width}x{res.camera.height}, RMS {res.rms_px:.3f} px from {len(res.used)} of {len(res.views)} view(s); "
          f"fx {K[0, 0]:.1f} fy {K[1, 1]:.1f} cx {K[0, 2]:.1f} cy {K[1, 2]:.1f}; dist {', '.join(f'{x:.4f}' for x in d)}")
    limit = THRESHOLDS["intrinsics_rms_px"]
    if res.rms_px > limit:
        print(f"warning: RMS {res.rms_px:.2f} px is above {limit:g} px: record the board again (sharp, flat, well lit)")
    if res.image_coverage < 0.5:
        print(f"warning: the board's corners reach only {res.image_coverage * 16:.0f} of 16 parts of the image: "
              "the lens distortion near the edges is poorly known; add views with the board near the corners")
    _deleted(caps, args.keep_images)
    return 0


# ------------------------------------------------------------------------------ extrinsics
def _extrinsics(args) -> int:
    from ..common.camera import Camera
    from ..common.config import ConfigError, load_site
    from .extrinsics import MAX_ITEM_M, assess, observe, rms
    from .frames import read_one
    from .intrinsics import read_quality
    from .markers import load_markers
    from .observations import Record, save_record
    from .report import THRESHOLDS
    from .siteedit import set_camera_calibration

    site_path = Path(args.site)
    if not site_path.is_file():
        raise CalibrateError(f"{site_path}: site file not found", 2)
    site_text = site_path.read_text()
    set_camera_calibration(site_text, str(site_path), args.room, args.camera, {}, args.source)  # room and camera known?
    markers = load_markers(args.markers)
    intr = Camera.load(args.intrinsics)
    quality = read_quality(args.intrinsics)
    caps = read_one(args.image)
    image = caps.frames[0].image
    h, w = image.shape[:2]
    if (w, h) != (intr.width, intr.height):
        if abs(w / h - intr.width / intr.height) > 0.01:
            raise CalibrateError(f"{args.image}: {w}x{h} pixels, but the intrinsics ({args.intrinsics}) are for "
                                 f"{intr.width}x{intr.height}, another shape: use the same camera mode for both", 2)
        intr = intr.scaled(w, h)
    try:
        obs, unknown, twice = observe(image, args.camera, markers)
    except CalibrateError as exc:
        raise CalibrateError(f"{args.markers}: {exc}", exc.code) from None
    if unknown:
        print(f"warning: marker id(s) {', '.join(map(str, unknown))} seen but not in {args.markers}: ignored")
    if twice:
        print(f"warning: marker id(s) {', '.join(map(str, twice))} seen more than once: ignored (each id once per room)")
    items = obs.items(markers)
    if len(items) < 2:
        seen = ", ".join(items) or "none"
        raise CalibrateError(f"{args.image}: camera {args.camera} sees {len(items)} of the markers and points in {args.markers} "
                             f"({seen}); at least 2 are needed, better 4 or more spread over its view of the floor "
                             "(are they in view, large enough, and printed from the dictionary the file names?)")
    a = assess({args.camera: obs}, {args.camera: intr}, markers)
    pose = a.poses[args.camera]
    if pose is None:
        raise CalibrateError(f"{args.image}: camera {args.camera} could not be placed from {', '.join(items)}")
    per = a.reprojection[args.camera]
    err = rms(per.values())
    print(f"camera {args.camera}: at {', '.join(f'{v:.3f}' for v in pose.center)} m, RMS reprojection {err:.2f} px over "
          f"{len(per)} item(s)")
    for k in items:
        ch = a.checks[k]
        off = "   –   " if ch.offset_m is None else f"{ch.offset_m * 100:6.1f} cm"
        px = f"{per[k]:5.2f} px" if k in per else "  not used"
        limit_cm = f"offset > {MAX_ITEM_M * 100:g} cm"
        note = f"  set aside: measured wrong? ({limit_cm})" if k in a.flagged else (
            f"  suspect ({limit_cm})" if ch.offset_m is not None and ch.offset_m > MAX_ITEM_M else "")
        print(f"  {k:24s} {px}  offset {off}{note}")
    limit = THRESHOLDS["extrinsics_rms_px"] * max(1.0, w / 1280)
    if err > limit:
        print(f"warning: RMS reprojection {err:.1f} px is above {limit:.1f} px: check the intrinsics file is this camera's, "
              "and that the markers lie flat")
    if len(items) < 4:
        print(f"warning: only {len(items)} item(s) in view: a wrongly measured marker cannot be found; 4 or more are better")
    calibration = {"K": np.round(pose.K, 4).tolist(), "dist": [float(f"{x:.6g}") for x in pose.dist],
                   "rvec": np.round(pose.rvec, 6).tolist(), "tvec": np.round(pose.tvec, 6).tolist(), "image_size": [w, h]}
    edit = set_camera_calibration(site_text, str(site_path), args.room, args.camera, calibration, args.source)
    diff = "".join(difflib.unified_diff(edit.old_text.splitlines(True), edit.new_text.splitlines(True), str(site_path), str(site_path)))
    print(diff, end="" if diff.endswith("\n") or not diff else "\n")
    if args.dry_run:
        print("dry run: nothing written, nothing deleted")
        return 0
    backup = site_path.with_name(site_path.name + ".bak")
    backup.write_text(edit.old_text)
    site_path.write_text(edit.new_text)
    print(f"wrote {site_path} (the previous version is {backup})" + ("" if edit.kept_layout else
          "; its layout could not be kept: comments are only in the backup"))
    extr = {"rms_px": round(err, 4), "flagged": a.flagged, "checks": [a.checks[k].to_json() for k in items]}
    qual = dict(quality, file=str(Path(args.intrinsics)))
    rec_path = save_record(site_path, Record(args.room, args.camera, obs, str(Path(args.markers)), qual, extr, unknown))
    print(f"recorded what the camera saw (pixel coordinates only) in {rec_path}")
    try:
        load_site(site_path)
    except ConfigError as exc:
        print(f"note: {site_path} is not a valid site yet ({len(exc.errors)} problem(s)): " + "; ".join(exc.errors))
    _deleted(caps, args.keep_images)
    return 0


# ------------------------------------------------------------------------------ report
def _report(args) -> int:
    from ..common.cli import load_site_or_exit
    from .markers import load_markers
    from .observations import load_record, markers_path
    from .report import build_report, write_report

    site = load_site_or_exit(args.site)
    room_id = args.room or (site.rooms[0].id if len(site.rooms) == 1 else None)
    if room_id is None:
        raise CalibrateError(f"{args.site}: the site has {len(site.rooms)} rooms; choose one with --room "
                             f"({', '.join(r.id for r in site.rooms)})", 2)
    try:
        room = site.room(room_id)
    except KeyError as exc:
        raise CalibrateError(f"{args.site}: {exc.args[0]}", 2) from None
    records = {c.id: load_record(args.site, room_id, c.id) for c in room.cameras}
    mpath = Path(args.markers) if args.markers else next((markers_path(args.site, r) for r in records.values() if r and r.markers_file), None)
    markers = None
    if mpath is not None:
        markers = load_markers(mpath)
    rep, extra = build_report(site, room_id, records, markers)
    paths = write_report(rep, extra, args.out)
    print(rep.summary())
    print(f"report: {paths['md']}, {paths['json']}, map: {paths['png']}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("calibrate", help="calibrate cameras: intrinsics from a printed board, extrinsics from floor markers, a quality report",
                       description="See docs/CALIBRATION.md for the installer's steps.")
    csub = p.add_subparsers(dest="calibrate_command", metavar="ACTION", required=True)

    b = csub.add_parser("board", help="write a printable calibration board (PNG at true size for the given dpi)")
    b.add_argument("--board", required=True, metavar="SPEC", help="chessboard:COLSxROWS:SQUARE or charuco:COLSxROWS:SQUARE:MARKER[:DICT] (metres)")
    b.add_argument("--out", required=True, metavar="BOARD.png")
    b.add_argument("--dpi", type=int, default=300)
    b.set_defaults(func=_guard(_board))

    m = csub.add_parser("markers", help="write one printable A4 page per ArUco marker of a markers file")
    m.add_argument("markers", metavar="MARKERS.yaml")
    m.add_argument("--out", required=True, metavar="DIR")
    m.add_argument("--dpi", type=int, default=300)
    m.set_defaults(func=_guard(_markers_print))

    i = csub.add_parser("intrinsics", help="K and distortion of one camera from images or a video of a board")
    i.add_argument("inputs", nargs="+", metavar="IMAGE_OR_VIDEO", help="image files, folders of images, or videos")
    i.add_argument("--board", required=True, metavar="SPEC", help="chessboard:COLSxROWS:SQUARE (inner corners) or charuco:COLSxROWS:SQUARE:MARKER[:DICT] (squares); metres")
    i.add_argument("--out", required=True, metavar="CAMERA.yaml", help="OpenCV FileStorage file to write (K, distortion, image size, RMS)")
    i.add_argument("--k3", action="store_true", help="also estimate k3 (wide-angle lenses; needs views near the image corners)")
    i.add_argument("--max-views", type=int, default=40, help="frames taken from a video, evenly spaced (default 40)")
    i.add_argument("--max-view-px", type=float, default=1.0, help="a view above max(this, 3 x median) RMS is rejected (default 1 px)")
    i.add_argument("--keep-images", action="store_true", help="do not delete the images/videos after a successful calibration")
    i.add_argument("--quiet", action="store_true", help="no per-view table")
    i.set_defaults(func=_guard(_intrinsics))

    e = csub.add_parser("extrinsics", help="place one camera in the room from floor markers and write it into the site file")
    e.add_argument("site", metavar="SITE.yaml")
    e.add_argument("image", metavar="IMAGE", help="one picture (or video: its first frame) from the camera, markers on the floor in view")
    e.add_argument("--room", required=True)
    e.add_argument("--camera", required=True)
    e.add_argument("--intrinsics", required=True, metavar="CAMERA.yaml", help="from `eldercare calibrate intrinsics`")
    e.add_argument("--markers", required=True, metavar="MARKERS.yaml", help="where the markers and measured points are (room coordinates)")
    e.add_argument("--source", metavar="URI", help="add the camera to the room with this source if the site file lacks it")
    e.add_argument("--dry-run", action="store_true", help="print the change to the site file; write and delete nothing")
    e.add_argument("--keep-images", action="store_true", help="do not delete the image after a successful calibration")
    e.set_defaults(func=_guard(_extrinsics))

    r = csub.add_parser("report", help="quality report of a room: reprojection, marker checks, camera agreement, coverage map, verdict")
    r.add_argument("site", metavar="SITE.yaml")
    r.add_argument("--room", help="room id (default: the only room)")
    r.add_argument("--markers", metavar="MARKERS.yaml", help="default: the one extrinsics used")
    r.add_argument("--out", required=True, metavar="DIR", help="where report.json, report.md and coverage.png go")
    r.set_defaults(func=_guard(_report))
