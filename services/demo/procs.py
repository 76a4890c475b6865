"""Child processes of the demo: start, watch, restart (like a restart policy), stop cleanly.

Each child is ``python -m services.cli <args>`` (the ``eldercare`` command) in its own session,
so a Ctrl-C in the terminal reaches only the supervisor, which then stops the children in order.
On Linux each child also gets SIGTERM if the supervisor dies (``PR_SET_PDEATHSIG``), so even a
killed supervisor leaves no orphans; and each child's watchdog (``services.common.stopping``) ends it
if that signal was lost or its stop never began.  Output (stdout and stderr) goes line by line to
``logs/<name>.log`` and to a callback that picks what the console shows.

Only the thread that created :class:`Supervisor` may start children: the parent-death signal
belongs to the thread that forked.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from services.common.stopping import PARENT_PID_ENV

PR_SET_PDEATHSIG = 1
QUICK_EXIT_S = 10.0  # a child that exits this soon after its start is crash-looping: its restart delay doubles
MAX_RESTART_DELAY_S = 30.0
LineHandler = Callable[[str, str], None]  # (child name, line)


def _die_with_parent() -> None:  # runs in the child between fork and exec
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


@dataclass
class ChildSpec:
    name: str  # "router", "alarm", "notify", "tracker", "capture-cam1"
    args: list[str]  # the eldercare subcommand and its arguments
    port: int | None = None  # HTTP port (router: its Zenoh port)
    before_restart: Callable[[], None] | None = None  # e.g. a capture resumes the scenario where it is now
    env: dict[str, str] = field(default_factory=dict)  # on top of the supervisor's (its bus user and password file)

    @property
    def command(self) -> list[str]:
        return [sys.executable, "-m", "services.cli", *self.args]


@dataclass
class Child:
    spec: ChildSpec
    log_path: Path
    proc: subprocess.Popen | None = None
    started_at: float = 0.0  # wall time of the latest start
    restarts: int = 0
    exits: list = field(default_factory=list)  # (wall time, returncode) of unexpected exits
    restart_at: float | None = None  # wall time of a pending restart
    quick_exits: int = 0  # exits in a row within QUICK_EXIT_S of their start (a crash loop backs off)
    reader: threading.Thread | None = None

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None

    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def info(self) -> dict:
        return {"pid": self.pid if self.running() else None, "port": self.spec.port, "command": ["eldercare", *self.spec.args],
                "started": self.started_at, "restarts": self.restarts, "exits": self.exits, "log": str(self.log_path)}


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class Supervisor:
    """Starts children, restarts those that die (after ``restart_delay_s``), stops them all."""

    def __init__(self, log_dir: Path, env: dict[str, str], on_line: LineHandler, on_change: Callable[[], None] = lambda: None,
                 restart_delay_s: float = 1.0, say: Callable[[str], None] = print):
        self.log_dir = Path(log_dir)
        self.env = env
        self.on_line = on_line
        self.on_change = on_change
        self.restart_delay_s = restart_delay_s
        self.say = say
        self.children: dict[str, Child] = {}
        self.stopping = False
        self._thread = threading.get_ident()

    # ---------------------------------------------------------------- start
    def start(self, spec: ChildSpec) -> Child:
        child = self.children.get(spec.name) or Child(spec, self.log_dir / f"{spec.name}.log")
        self.children[spec.name] = child
        self._spawn(child)
        return child

    def _spawn(self, child: Child) -> None:
        if threading.get_ident() != self._thread:
            raise RuntimeError("children are started by the supervisor's own thread (their parent-death signal is per thread)")
        log = open(child.log_path, "a", buffering=1)
        log.write(f"--- {time.strftime('%H:%M:%S')} $ eldercare {' '.join(child.spec.args)}\n")
        env = {**self.env, **child.spec.env, PARENT_PID_ENV: str(os.getpid())}  # its watchdog ends it if this process dies
        child.proc = subprocess.Popen(child.spec.command, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, bufsize=1, start_new_session=True,
                                      preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
        child.started_at = time.time()
        child.restart_at = None
        child.reader = threading.Thread(target=self._read, args=(child.name, child.proc, log), name=f"log:{child.name}", daemon=True)
        child.reader.start()
        self.on_change()

    def _read(self, name: str, proc: subprocess.Popen, log) -> None:
        try:
            for line in proc.stdout:  # type: ignore[union-attr]
                log.write(line)
                self.on_line(name, line.rstrip("\n"))
        finally:
            log.close()

    # ---------------------------------------------------------------- watch
    def check(self) -> None:
        """Notice children that died and restart them when their delay is over (call it often)."""
        now = time.time()
        for child in self.children.values():
            if self.stopping or child.proc is None:
                continue
            code = child.proc.poll()
            if code is not None and child.restart_at is None:
                child.exits.append((round(now, 3), code))
                child.quick_exits = child.quick_exits + 1 if now - child.started_at < QUICK_EXIT_S else 0
                delay = min(MAX_RESTART_DELAY_S, self.restart_delay_s * 2 ** max(0, child.quick_exits - 1))
                child.restart_at = now + delay
                self.say(f"!! {child.name} stopped ({describe_exit(code)}); restarting it in {delay:g} s"
                         + (f" (exited {child.quick_exits} times in a row right after starting: see {child.log_path})" if child.quick_exits > 1 else ""))
                self.on_change()
            elif child.restart_at is not None and now >= child.restart_at:
                if child.spec.before_restart:
                    child.spec.before_restart()
                child.restarts += 1
                self._spawn(child)
                self.say(f"   {child.name} restarted (pid {child.pid})")

    # ----------------------------------------------------------------- stop
    def stop(self, names: list[str] | None = None, timeout_s: float = 8.0) -> list[str]:
        """SIGTERM the children (all, or those named), wait, SIGKILL stragglers; returns who needed SIGKILL."""
        self.stopping = True
        chosen = [self.children[n] for n in (names if names is not None else list(self.children))]
        alive = [c for c in chosen if c.running()]
        for c in alive:
            c.proc.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
        deadline = time.monotonic() + timeout_s
        killed = []
        for c in alive:
            try:
                c.proc.wait(max(0.0, deadline - time.monotonic()))  # type: ignore[union-attr]
            except subprocess.TimeoutExpired:
                killed.append(c.name)
                c.proc.kill()  # type: ignore[union-attr]
                c.proc.wait(5)  # type: ignore[union-attr]
        for c in chosen:
            if c.reader is not None:
                c.reader.join(2.0)
        return killed


def child_env(secrets_dir: Path, base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the demo's children: no real Twilio or webhook credentials of the user's
    shell (the demo never sends an SMS), secrets from the run directory, one thread per library pool."""
    env = {k: v for k, v in (base if base is not None else os.environ).items()
           if not (k.startswith(("TWILIO_", "ELDERCARE_TWILIO_", "ELDERCARE_API_TOKEN", "ELDERCARE_WEBHOOK_SECRET", "ELDERCARE_BUS_")))}
    env.update({"ELDERCARE_SECRETS_DIR": str(secrets_dir), "PYTHONUNBUFFERED": "1", "OMP_NUM_THREADS": "1",
                "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"})
    return env
