"""``sim://`` video sources: one camera of a scenario, streamed like a real camera.

URI: ``sim://<scenario-name-or-path>[?realtime=0|1&loop=0|1&seed=N&start=S&epoch=T]#<camera-id>``,
e.g. ``sim://fall-forward?realtime=0#cam2`` or ``sim:///abs/dir/my.yaml#cam1``.  The camera may be
left out when the scenario has a single camera.

``epoch=T`` (Unix seconds) puts scenario time 0 at wall-clock time T: the camera shows the frame
of the world at the current time, whenever its process started (a site whose captures run in
separate containers, started seconds apart, sees one world; a restarted capture resumes where the
world is). Like a live camera it drops the frames it had no time to read; before T it waits.

``read()`` returns the next BGR frame (None at the end unless loop).  While the camera is in a
failure window it raises ``SimCameraFailure`` (an ``OSError``) and time goes on.  A source
re-opened with the same URI after a failure resumes where the failed one was (plus the wall
time that passed, when realtime), so a watchdog that reopens a failed camera sees the scenario
go on rather than restart.
"""
from __future__ import annotations

import threading
import time
from urllib.parse import parse_qsl

import numpy as np

from services.common.camera import Camera

from .scenario import ScenarioError, load_scenario
from .world import Simulation

SCHEME = "sim://"
_QUERY_KEYS = {"realtime", "loop", "seed", "start", "epoch"}


class SimCameraFailure(OSError):
    """The simulated camera delivers no frame (a failure window of the scenario)."""


# URI -> (scenario time reached, monotonic time) of a source that failed: a reopen resumes there
_resume: dict[str, tuple[float, float]] = {}
_resume_lock = threading.Lock()


def _flag(uri: str, key: str, value: str) -> bool:
    if value not in ("0", "1", "true", "false"):
        raise ValueError(f"{uri}: query {key}={value!r}: expected 0 or 1")
    return value in ("1", "true")


def parse_uri(uri: str) -> tuple[str, str | None, dict]:
    """(scenario name or path, camera id or None, options) of a sim:// URI; ValueError names what is wrong."""
    if not isinstance(uri, str) or not uri.startswith(SCHEME):
        raise ValueError(f"{uri!r}: not a sim:// URI (expected sim://SCENARIO#CAMERA)")
    rest = uri[len(SCHEME):]
    rest, _, camera = rest.partition("#")
    spec, _, query = rest.partition("?")
    if not spec:
        raise ValueError(f"{uri}: no scenario (expected sim://SCENARIO#CAMERA, e.g. sim://fall-forward#cam1)")
    opts: dict = {"realtime": True, "loop": False, "seed": 0, "start": 0.0}
    for key, value in parse_qsl(query, keep_blank_values=True, strict_parsing=False):
        if key not in _QUERY_KEYS:
            raise ValueError(f"{uri}: unknown query key {key!r} (known: {', '.join(sorted(_QUERY_KEYS))})")
        if key in ("realtime", "loop"):
            opts[key] = _flag(uri, key, value)
        else:
            try:
                opts[key] = int(value) if key == "seed" else float(value)
            except ValueError:
                raise ValueError(f"{uri}: query {key}={value!r}: expected a number") from None
    return spec, (camera or None), opts


class SimSource:
    """A video source playing one camera of a scenario."""

    def __init__(self, uri: str, simulation: Simulation | None = None):
        spec, camera_id, opts = parse_uri(uri)
        self.uri = uri
        if simulation is None:
            try:
                scenario = load_scenario(spec)
            except ScenarioError as exc:
                raise ValueError(f"{uri}: {exc}") from None
            simulation = Simulation(scenario, seed=opts["seed"])
        self.sim = simulation
        ids = self.sim.camera_ids
        if camera_id is None:
            if len(ids) != 1:
                raise ValueError(f"{uri}: say which camera after '#' (cameras: {', '.join(ids)})")
            camera_id = ids[0]
        if camera_id not in ids:
            raise ValueError(f"{uri}: no camera {camera_id!r} in scenario {spec!r} (cameras: {', '.join(ids)})")
        self.camera_id = camera_id
        self.realtime, self.loop = opts["realtime"], opts["loop"]
        self._count = self.sim.frame_count(camera_id)
        self._next = int(round(opts["start"] * self.sim.fps))
        with _resume_lock:
            resumed = _resume.pop(uri, None)
        if resumed is not None:
            t_failed, wall = resumed
            t_now = t_failed + (time.monotonic() - wall if self.realtime else 0.0)
            self._next = int(np.ceil(t_now * self.sim.fps - 1e-9))
        self._epoch = time.monotonic() - self._next / self.sim.fps
        self._t = self._next / self.sim.fps
        self._wall_epoch = opts.get("epoch") if self.realtime else None
        self._closed = False

    # ---------------------------------------------------------------- properties
    @property
    def fps(self) -> float:
        return self.sim.fps

    @property
    def camera(self) -> Camera:
        return self.sim.camera(self.camera_id)

    @property
    def width(self) -> int:
        return self.camera.width

    @property
    def height(self) -> int:
        return self.camera.height

    @property
    def colour(self) -> bool:
        return self.sim.sim_camera(self.camera_id).colour

    @property
    def t(self) -> float:
        """Scenario time of the last frame read (or attempted)."""
        return self._t

    @property
    def frame_count(self) -> int:
        return self._count

    # -------------------------------------------------------------------- reading
    def read(self) -> np.ndarray | None:
        if self._closed:
            raise ValueError(f"{self.uri}: source is closed")
        if self._wall_epoch is not None:
            return self._read_wall()
        if self._next >= self._count:
            if not self.loop:
                return None
            self._next = 0
            self._epoch = time.monotonic()
        i = self._next
        if self.realtime:
            delay = self._epoch + i / self.fps - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:  # the reader fell behind: pace from now on, no burst of late frames
                self._epoch -= delay
        self._next = i + 1
        self._t = i / self.fps
        if self.sim.camera_failed(self.camera_id, self._t):
            with _resume_lock:
                _resume[self.uri] = (self._next / self.fps, time.monotonic())
            raise SimCameraFailure(f"{self.uri}: camera {self.camera_id} failed (scenario failure window at t={self._t:.2f}s)")
        with _resume_lock:
            _resume.pop(self.uri, None)
        return self.sim.render(self.camera_id, i).image

    def _read_wall(self) -> np.ndarray | None:
        """The frame of the world now (``epoch``): wait for the next one, skip those already past."""
        t_wall = time.time() - self._wall_epoch
        due = int(np.floor(t_wall * self.sim.fps + 1e-9))
        if due < self._next:
            time.sleep(max(0.0, self._next / self.sim.fps - t_wall))
        i = max(due, self._next)
        if i >= self._count and not self.loop:
            return None
        self._next = i + 1
        i %= self._count
        self._t = i / self.sim.fps
        if self.sim.camera_failed(self.camera_id, self._t):
            raise SimCameraFailure(f"{self.uri}: camera {self.camera_id} failed (scenario failure window at t={self._t:.2f}s)")
        return self.sim.render(self.camera_id, i).image

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> "SimSource":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def open_sim(uri: str) -> SimSource:
    return SimSource(uri)
