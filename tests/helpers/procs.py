"""Start and stop real processes (router, services) on 127.0.0.1 for tests."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


PORT_SPAN = 1500  # ports per pytest-xdist worker, from PORT_BASE


def _port_base() -> int:
    """Below the kernel's ephemeral range (32768-60999 by default), where no client socket is given a port
    (a port the kernel handed out as free was taken by an outgoing connection before the server bound it:
    'address already in use'); a span of its own for each xdist worker, so two workers never pick one."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:]
    return 20000 + PORT_SPAN * ((int(worker) if worker.isdigit() else 0) % 8)


_PORTS = iter(range(0))


def free_port() -> int:
    """A port on 127.0.0.1 nothing listens on, not handed out before by this process (see ``_port_base``)."""
    global _PORTS
    for _ in range(2 * PORT_SPAN):
        port = next(_PORTS, None)
        if port is None:
            start = _port_base() + (os.getpid() * 7) % PORT_SPAN  # another pytest run at once starts elsewhere
            _PORTS = iter([*range(start, _port_base() + PORT_SPAN), *range(_port_base(), start)])
            continue
        with socket.socket() as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError(f"no free port in {_port_base()}-{_port_base() + PORT_SPAN - 1}")


def cut_connections(socks: list[socket.socket]) -> None:
    """A test server dies: every open connection is shut down at once (clients see it end)."""
    for s in socks:
        try:
            s.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass


def wait_port(port: int, timeout: float = 15.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with socket.socket() as s:
            s.settimeout(0.2)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port} after {timeout} s")


def eldercare(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1", **kw.pop("env", {}))
    return subprocess.Popen([sys.executable, "-m", "services.cli", *args], cwd=kw.pop("cwd", ROOT), env=env,
                            stdout=kw.pop("stdout", subprocess.PIPE), stderr=kw.pop("stderr", subprocess.STDOUT), text=True, **kw)


def stop(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 10.0) -> None:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


class Router:
    def __init__(self, port: int):
        self.port = port
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> None:
        self.proc = eldercare("router", "--listen", self.endpoint, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        wait_port(self.port)

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.proc is not None:
            stop(self.proc, sig)
            self.proc = None

    def restart(self, down_s: float = 1.0) -> None:
        self.stop(signal.SIGKILL)
        time.sleep(down_s)
        self.start()
