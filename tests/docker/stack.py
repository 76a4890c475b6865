"""One compose project of tests/docker: a simulated site, its generated compose file, the running stack.

The project directory (services.deploy.simsite, as ``make compose-demo`` writes it) is what a
user's checkout holds for ``docker compose``: ``site/``, ``deploy/zenoh/`` (the repository's
router configurations), ``deploy/secrets.env`` and ``docker-compose.yml`` written by
``eldercare deploy compose`` itself. Only the image (the one built for this tree) and the site
differ from what a user gets; published ports are bound to 127.0.0.1. The site's one contact
gets SMS through the fake Twilio, which listens on the project network's gateway.
"""
from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import sys
import tempfile
import time
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import yaml

from services.deploy import simsite
from services.deploy.simsite import SimRoom

from helpers.fake_twilio import FakeTwilio
from helpers.procs import free_port

from .engine import ROOT, run

SITE_ID = "dockerflat"
PHONE = "+34600111222"


@dataclass
class Stack:
    """A compose project: write it, run it, look at it from the host."""

    name: str
    dir: Path
    compose: list[str]
    image: str
    rooms: list[SimRoom]
    dwell_s: float = 20.0
    offline_s: float = 10.0
    twilio: object | None = None  # the fake, started on the project network's gateway
    epoch: float = 0.0
    alarm_port: int = field(default_factory=free_port)
    notify_port: int = field(default_factory=free_port)
    token: str = field(default_factory=lambda: secrets.token_hex(32))
    sms: bool = True  # the one contact: SMS through the fake Twilio, or the console channel (notify's log)
    site_extra: dict = field(default_factory=dict)
    publish_address: str = "127.0.0.1"  # host address of the published ports
    log: list[str] = field(default_factory=list)
    up_at: float = 0.0

    # ------------------------------------------------------------------ files
    def write(self, twilio_url: str = "http://twilio.invalid", account_sid: str = "", auth_token: str = "") -> None:
        """The project directory (services.deploy.simsite) with one contact: SMS through Twilio at ``twilio_url``, or console."""
        if self.sms:
            contact = {"id": "daughter", "name": "Ana", "phone": PHONE, "language": "en", "channels": ["sms"]}
            notify = {"twilio_from": "+15005550006", "twilio_base_url": twilio_url}
        else:
            contact, notify = {"id": "family", "name": "Family", "channels": ["console"]}, {"dry_run": True}
        simsite.write(simsite.SimProject(
            self.rooms, self.epoch, site_id=SITE_ID, dwell_s=self.dwell_s, offline_s=self.offline_s,
            alarm_port=self.alarm_port, notify_port=self.notify_port, token=self.token, contacts=[contact], notify=notify,
            twilio_account_sid=account_sid, twilio_auth_token=auth_token, site_extra=self.site_extra), self.dir, ROOT)

    def generate(self, *extra: str) -> dict:
        """``eldercare deploy compose site/site.yaml --out docker-compose.yml`` in the project directory."""
        proc = run(sys.executable, "-m", "services.cli", "deploy", "compose", "site/site.yaml", "--out", "docker-compose.yml",
                   "--image", self.image, "--publish-address", self.publish_address, *extra, cwd=self.dir, timeout=60)
        assert "warning" not in proc.stderr, proc.stderr
        return yaml.safe_load((self.dir / "docker-compose.yml").read_text())

    # ---------------------------------------------------------------- compose
    def c(self, *args: str, timeout: float = 180, check: bool = True):
        return run(*self.compose, "-p", self.name, "-f", str(self.dir / "docker-compose.yml"), *args,
                   cwd=self.dir, timeout=timeout, check=check)

    def network_gateway(self) -> str:
        net = f"{self.name}_default"
        cfg = json.loads(run("docker", "network", "inspect", net, "--format", "{{json .IPAM.Config}}").stdout)
        return cfg[0]["Gateway"]

    def services(self) -> list[str]:
        return list(yaml.safe_load((self.dir / "docker-compose.yml").read_text())["services"])

    def container(self, service: str) -> str:
        ids = run("docker", "ps", "-aq", "--filter", f"label=com.docker.compose.project={self.name}",
                  "--filter", f"label=com.docker.compose.service={service}").stdout.split()
        assert len(ids) == 1, f"{service}: containers {ids}"
        return ids[0]

    def state(self, service: str) -> dict:
        return json.loads(run("docker", "inspect", "--format", "{{json .State}}", self.container(service)).stdout)

    def health(self, service: str) -> str:
        st = self.state(service)
        return (st.get("Health") or {}).get("Status", "none") if st["Running"] else st["Status"]

    def restarts(self, service: str) -> int:
        return int(run("docker", "inspect", "--format", "{{.RestartCount}}", self.container(service)).stdout)

    def crash(self, service: str) -> int:
        """SIGKILL the service's process from the host, as the kernel's OOM killer or a crash would end it;
        its container exits and Docker applies the restart policy. (``docker kill`` is an operator's stop
        to Docker: it sets the container "manually stopped" and ``restart: unless-stopped`` leaves it down.)"""
        init = int(run("docker", "inspect", "--format", "{{.State.Pid}}", self.container(service)).stdout)
        children = Path(f"/proc/{init}/task/{init}/children").read_text().split()  # init: true: docker-init, then eldercare
        assert len(children) == 1, f"{service}: docker-init has children {children}"
        pid = int(children[0])
        os.kill(pid, signal.SIGKILL)
        return pid

    def wait_healthy(self, services: list[str] | None = None, timeout: float = 150) -> float:
        """Seconds until every (given) service is healthy by its compose healthcheck."""
        t0 = time.monotonic()
        names = services or self.services()
        while True:
            states = {n: self.health(n) for n in names}
            if all(s == "healthy" for s in states.values()):
                return time.monotonic() - t0
            if time.monotonic() - t0 > timeout:
                raise AssertionError(f"not healthy within {timeout:.0f} s: {states}\n{self.logs(tail=15)}")
            time.sleep(1.0)

    def logs(self, service: str | None = None, tail: int = 200) -> str:
        return self.c("logs", "--no-color", "--tail", str(tail), *([service] if service else []), check=False, timeout=60).stdout

    def exec_py(self, service: str, code: str, timeout: float = 30) -> str:
        """Run Python in a service's container (a read of its own /status: capture and tracker publish no port)."""
        proc = run("docker", "exec", self.container(service), "python", "-c", code, timeout=timeout, check=False)
        if proc.returncode != 0:
            raise RuntimeError(f"{service}: {proc.stderr.strip()[-500:]}")
        return proc.stdout

    def status_inside(self, service: str, port: int) -> dict:
        return json.loads(self.exec_py(service, f"import urllib.request as u; print(u.urlopen('http://127.0.0.1:{port}/status', timeout=4).read().decode())"))

    # ------------------------------------------------------------- the host side
    def api(self, path: str, port: int | None = None) -> httpx.Response:
        return httpx.get(f"http://{self.publish_address}:{port or self.alarm_port}{path}", timeout=5,
                         headers={"Authorization": f"Bearer {self.token}"})

    def alarms(self, kind: str | None = None) -> list[dict]:
        return self.api("/alarms" + (f"?kind={kind}" if kind else "")).json()

    def fall_alarm_near(self, floor_at: float) -> dict | None:
        """The fall alarm raised for the fall that reached the floor at ``floor_at`` (wall clock)."""
        return next((a for a in self.alarms("fall") if abs(a["started"] - floor_at) < 8.0), None)

    def next_floor_time(self, room: SimRoom) -> float:
        """Wall-clock time she reaches the floor in the next cycle in which she has not reached it yet."""
        return self.world_time(room, simsite.events(room.scenario)["reached_floor"])

    def world_time(self, room: SimRoom, t: float) -> float:
        """Wall-clock time of scenario time ``t`` in the next cycle of ``room`` that has not reached ``t`` yet."""
        period = room.scenario["duration_s"]
        k = max(0, int((time.time() - self.epoch - t) // period) + 1)
        return self.epoch + k * period + t

    def scenario_t(self, room: SimRoom) -> float:
        return (time.time() - self.epoch) % room.scenario["duration_s"]

    def note(self, line: str) -> None:
        self.log.append(line)
        print(line)


@contextmanager
def running(stack: Stack, facts: dict, artifact: str):
    """Write the project, generate its compose file, start the fake Twilio on the project network's gateway
    (SMS sites), ``up -d``; afterwards write ``facts`` and the logs to test-artifacts/docker/ and remove the
    project with its volumes (unless ELDERCARE_DOCKER_KEEP is set)."""
    stack.write()
    stack.generate()
    stack.c("up", "--no-start", "--no-build")  # creates the project network: the fake Twilio listens on its gateway
    with ExitStack() as cleanup:
        if stack.sms:
            stack.twilio = cleanup.enter_context(FakeTwilio(host=stack.network_gateway()))
        stack.epoch = time.time()
        if stack.twilio:
            stack.write(stack.twilio.url, stack.twilio.account_sid, stack.twilio.auth_token)
        else:
            stack.write()
        stack.up_at = time.monotonic()
        try:
            stack.c("up", "-d", "--no-build", timeout=300)
            yield stack
        finally:
            out = ROOT / "test-artifacts" / "docker"
            out.mkdir(parents=True, exist_ok=True)
            (out / f"{artifact}.json").write_text(json.dumps(facts, indent=2) + "\n")
            (out / f"{artifact}.log").write_text(stack.logs(tail=400))
            if not os.environ.get("ELDERCARE_DOCKER_KEEP"):
                remove_project(stack.name, stack.dir, stack.compose)


def eventually(predicate, timeout: float, interval: float = 0.25):
    """The first truthy value of ``predicate()`` within ``timeout`` (errors while a service restarts count as not yet)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            value = predicate()
            if value:
                return value
        except (httpx.HTTPError, RuntimeError, KeyError, ValueError, TypeError):
            pass
        if time.monotonic() > deadline:
            return None
        time.sleep(interval)


def sleep_until(t: float) -> None:
    time.sleep(max(0.0, t - time.time()))


def project_name(prefix: str) -> str:
    return re.sub(r"[^a-z0-9]", "", f"{prefix}{secrets.token_hex(3)}")


def project_dir(prefix: str) -> Path:
    """A directory of the test's own (not pytest's tmp_path: other pytest runs on the machine rotate those,
    and this one is bind-mounted into running containers)."""
    return Path(tempfile.mkdtemp(prefix=f"eldercare-{prefix}-"))


def remove_project(name: str, directory: Path, compose: list[str]) -> None:
    """``down -v``; what is left of the project (its directory gone: compose cannot read the file) by its labels."""
    if (directory / "docker-compose.yml").exists():
        run(*compose, "-p", name, "-f", str(directory / "docker-compose.yml"), "down", "-v", "-t", "5", cwd=directory, timeout=180, check=False)
    label = f"label=com.docker.compose.project={name}"
    for kind in ("container", "volume", "network"):
        ids = run("docker", kind, "ls", "-q", *(["-a"] if kind == "container" else []), "--filter", label, check=False).stdout.split()
        if ids:
            run("docker", kind, "rm", *(["-f"] if kind != "network" else []), *ids, check=False, timeout=120)
    shutil.rmtree(directory, ignore_errors=True)
