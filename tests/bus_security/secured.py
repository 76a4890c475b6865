"""A real router started with what ``eldercare deploy bus-secrets`` generates, and sessions that use it.

Everything runs on 127.0.0.1: the site file is the example site (deploy/examples/site.yaml, site
``grandma-flat``: living with cam1..cam4, bedroom with cam1, cam2) with ``bus.connect`` moved to a
free port; the router is ``eldercare router --config OUT/main/router/router.json5``, a separate
process; sessions open with :func:`services.common.bus.zenoh_config`, the services' own code path,
with the user and the password file that bus-secrets wrote for that user.
"""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml
import zenoh

from helpers.procs import ROOT, eldercare, free_port, stop, wait_port
from services.common.bus import zenoh_config
from services.common.config.site import BusConfig

EXAMPLE = ROOT / "deploy" / "examples" / "site.yaml"
SITE = "grandma-flat"


def write_site(d: Path, port: int, mqtt: bool = False) -> Path:
    """The example site in ``d/site/site.yaml`` (its own directory: the secrets go beside it, never in it)."""
    data = yaml.safe_load(EXAMPLE.read_text())
    for room in data["rooms"]:
        for cam in room["cameras"]:
            if cam["calibration"].get("file"):
                cam["calibration"]["file"] = str(EXAMPLE.parent / cam["calibration"]["file"])
    data["bus"] = {"mode": "client", "connect": [f"tcp/127.0.0.1:{port}"]}
    if mqtt:
        data["mqtt"] = {"enabled": True}
    (d / "site").mkdir(parents=True, exist_ok=True)
    path = d / "site" / "site.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "services.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def read_json5(path: Path) -> dict:
    """The generated router.json5 (JSON behind a comment header)."""
    return json.loads("".join(line for line in path.read_text().splitlines(keepends=True) if not line.startswith("//")))


class RouterProc:
    """``eldercare router --config FILE`` on 127.0.0.1; ``port``: the TCP port the services dial."""

    def __init__(self, config: Path, port: int):
        self.config, self.port = config, port
        self.proc = eldercare("router", "--config", str(config), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            wait_port(port)
        except TimeoutError:
            stop(self.proc)
            raise AssertionError(f"the router did not start: {self.proc.stdout.read()}") from None

    def stop(self) -> None:
        stop(self.proc)


class Secured:
    """One box: the site file, the generated secrets in ``out``, the router running them."""

    def __init__(self, tmp: Path, acl: bool = True, mqtt: bool = False):
        self.port = free_port()
        self.site = write_site(tmp, self.port, mqtt)
        self.out = tmp / "bus"
        r = cli("deploy", "bus-secrets", str(self.site), "--out", str(self.out), "--router-dir", str(self.out / "main" / "router"),
                "--listen", f"tcp/127.0.0.1:{self.port}")
        assert r.returncode == 0, r.stderr
        config = self.out / "main" / "router" / "router.json5"
        if not acl:  # the control: the same router without its access control
            conf = read_json5(config)
            del conf["access_control"]
            config = tmp / "router-no-acl.json5"
            config.write_text(json.dumps(conf))
        self.router = RouterProc(config, self.port)

    def password_file(self, user: str, box: str = "main") -> Path:
        return self.out / box / "passwords" / user

    def bus_config(self, user: str | None, password_file: Path | None = None, port: int | None = None) -> BusConfig:
        return BusConfig(mode="client", connect=[f"tcp/127.0.0.1:{port or self.port}"], user=user,
                         password_file=str(password_file or self.password_file(user)) if user else None)

    def session(self, user: str | None, password_file: Path | None = None, port: int | None = None, wait: bool = True) -> zenoh.Session:
        return open_session(self.bus_config(user, password_file, port), 10.0 if wait else 0.0)

    def stop(self) -> None:
        self.router.stop()


def open_session(cfg: BusConfig, timeout_s: float = 10.0) -> zenoh.Session:
    """A session as the services open it (:func:`zenoh_config`), except that it gives up after
    ``timeout_s`` (ZError) where a service waits for its router forever: a refused session must
    fail the test, not hang it (a blocked zenoh.open is beyond pytest-timeout's signal)."""
    conf = zenoh_config(cfg)
    conf.insert_json5("connect/timeout_ms", str(int(timeout_s * 1000)))
    conf.insert_json5("connect/exit_on_failure", "true")
    return zenoh.open(conf)


class Heard:
    """Every sample a session receives on a key expression (recorded on Zenoh's thread, nothing else)."""

    def __init__(self, session: zenoh.Session, key: str, liveliness: bool = False):
        self.samples: list[tuple[str, bytes]] = []
        self.lock = threading.Lock()
        if liveliness:
            self.sub = session.liveliness().declare_subscriber(key, self._on, history=True)
        else:
            self.sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.samples.append((str(sample.key_expr), sample.payload.to_bytes()))

    def keys(self) -> list[str]:
        with self.lock:
            return [k for k, _ in self.samples]

    def has(self, key: str, payload: bytes | None = None) -> bool:
        with self.lock:
            return any(k == key and (payload is None or p == payload) for k, p in self.samples)


def wait_for(pred, timeout: float = 10.0, every: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(every)
    return pred()
