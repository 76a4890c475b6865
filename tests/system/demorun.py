"""Drive a real ``eldercare demo`` process (and so the whole system) from a test.

The demo writes ``demo.json`` (ports, pids, restarts, the scenario clock) and ``alarms.jsonl``
into its run directory; its console output is collected line by line.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

import httpx
from prometheus_client.parser import text_string_to_metric_families

from helpers.procs import eldercare


class DemoRun:
    def __init__(self, run_dir: Path, *args: str):
        self.run_dir = Path(run_dir)
        # its own process group, like a command in a terminal: Ctrl-C there reaches the whole group
        # --duration: a demo orphaned by a killed test run ends by itself
        self.proc = eldercare("demo", "--no-browser", "--port-base", "0", "--run-dir", str(self.run_dir), "--duration", "240", *args,
                              start_new_session=True)
        self.lines: list[tuple[float, str]] = []
        self._cv = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.started = time.time()

    def _read(self) -> None:
        for line in self.proc.stdout:  # type: ignore[union-attr]
            with self._cv:
                self.lines.append((time.time(), line.rstrip("\n")))
                self._cv.notify_all()
        with self._cv:
            self._cv.notify_all()

    @property
    def output(self) -> str:
        with self._cv:
            return "\n".join(line for _, line in self.lines)

    def wait_line(self, pattern: str, timeout: float, after: int = 0) -> tuple[int, float, re.Match]:
        """The first console line at index >= ``after`` matching ``pattern``: (index, arrival time, match)."""
        rx = re.compile(pattern)
        deadline = time.monotonic() + timeout
        with self._cv:
            while True:
                for i in range(after, len(self.lines)):
                    m = rx.search(self.lines[i][1])
                    if m:
                        return i, self.lines[i][0], m
                if self.proc.poll() is not None and not self._reader.is_alive():
                    raise AssertionError(f"the demo exited ({self.proc.returncode}) before printing /{pattern}/:\n{self.output}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no line /{pattern}/ within {timeout} s:\n{self.output}")
                self._cv.wait(min(left, 0.5))

    def count(self, pattern: str) -> int:
        rx = re.compile(pattern)
        with self._cv:
            return sum(1 for _, line in self.lines if rx.search(line))

    # ------------------------------------------------------------ state
    def state(self) -> dict:
        return json.loads((self.run_dir / "demo.json").read_text())

    def scenario_t(self) -> float | None:
        t0 = self.state().get("scenario_t0")
        return None if t0 is None else time.time() - t0

    def wait_scenario_t(self, t: float, timeout: float = 120.0) -> None:
        deadline = time.monotonic() + timeout
        while (self.scenario_t() or -1.0) < t:
            assert time.monotonic() < deadline, f"scenario time {t} s not reached:\n{self.output}"
            time.sleep(0.1)

    def port(self, name: str) -> int:
        return self.state()["processes"][name]["port"]

    def url(self, name: str, path: str = "") -> str:
        return f"http://127.0.0.1:{self.port(name)}{path}"

    def get(self, name: str, path: str, timeout: float = 3.0) -> httpx.Response:
        return httpx.get(self.url(name, path), timeout=timeout)

    def status(self, name: str) -> dict:
        return self.get(name, "/status").json()

    def metric(self, name: str, family: str, **labels: str) -> float | None:
        """The value of one sample of ``family`` in ``name``'s /metrics (None when absent)."""
        for fam in text_string_to_metric_families(self.get(name, "/metrics").text):
            for s in fam.samples:
                if s.name in (family, f"{family}_total") and all(s.labels.get(k) == v for k, v in labels.items()):
                    return s.value
        return None

    def answers(self, name: str) -> bool:
        try:
            return self.get(name, "/livez", timeout=1.0).status_code == 200
        except httpx.HTTPError:
            return False

    def alarm_events(self) -> list[dict]:
        path = self.run_dir / "alarms.jsonl"
        return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []

    # ---------------------------------------------------------- faults
    def kill(self, name: str, sig: int = signal.SIGKILL) -> int:
        pid = self.state()["processes"][name]["pid"]
        assert pid, f"{name} is not running"
        os.kill(pid, sig)
        return pid

    def wait_restarted(self, name: str, restarts: int, timeout: float = 30.0) -> None:
        """Until the supervisor has restarted ``name`` ``restarts`` times and it answers /livez again."""
        deadline = time.monotonic() + timeout
        while True:
            p = self.state()["processes"][name]
            if p["restarts"] >= restarts and p["pid"] and (name == "router" or self.answers(name)):
                return
            assert time.monotonic() < deadline, f"{name} was not restarted and back within {timeout} s:\n{self.output}"
            time.sleep(0.1)

    # ------------------------------------------------------------ stop
    def interrupt(self, timeout: float = 40.0) -> int:
        """Ctrl-C in a terminal: SIGINT to the demo's process group; the demo's exit code."""
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        finally:
            self._reader.join(5)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(40)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


def processes_mentioning(text: str) -> list[int]:
    """Pids of live processes whose command line contains ``text`` (zombies excluded)."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if text in cmd and state != "Z":
            out.append(int(d.name))
    return out


def alive(pid: int) -> bool:
    """Whether ``pid`` is a live (not zombie) process."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False
