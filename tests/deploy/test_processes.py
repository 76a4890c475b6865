"""Every service of docker-compose.yml starts as a plain process with its command and environment.

No Docker engine here, so the container is replaced by what it would run: the image's entrypoint
``eldercare`` with the service's ``command``, its ``environment`` and its ``env_file``
(``deploy/secrets.env.example`` standing in for ``deploy/secrets.env``).  Only what a container
provides is rewritten: ``/config`` (the mounted site directory) becomes a copy of the site
directory whose bus endpoint is a real router on 127.0.0.1 and whose cameras read local files
(no traffic to the example's camera addresses), ``--host 0.0.0.0`` becomes 127.0.0.1, each
``--port`` a free port and ``/data`` a temporary directory. The bus is authenticated as in a box:
``eldercare deploy bus-secrets`` makes the users, passwords and access control of that site, the
router runs that configuration, and each service gets its compose secret ``bus_password`` (its own
password file) with its ``ELDERCARE_BUS_USER``.  Then ``/livez`` must answer 200, and the
service's own healthcheck command must exit 0 exactly when ``/readyz`` answers 200.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import yaml

from bus_security.secured import RouterProc, cli
from helpers.procs import eldercare, free_port, stop

from .spec import CHECKED_IN, EXAMPLE_DIR, ROOT


def env_file(path) -> dict[str, str]:
    """KEY=VALUE lines as docker compose reads an env_file (comments and blank lines skipped)."""
    out = {}
    for n, line in enumerate(path.read_text().splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        key, sep, value = line.partition("=")
        assert sep and key.strip(), f"{path}:{n}: expected KEY=VALUE"
        out[key.strip()] = value
    return out


def local_site(tmp_path, router_endpoint: str):
    site_dir = tmp_path / "config"
    shutil.copytree(EXAMPLE_DIR, site_dir)
    data = yaml.safe_load((site_dir / "site.yaml").read_text())
    data["bus"]["connect"] = [router_endpoint]
    for room in data["rooms"]:
        for cam in room["cameras"]:
            cam["source"] = str(tmp_path / f"no-such-camera-{room['id']}-{cam['id']}.mp4")
    (site_dir / "site.yaml").write_text(yaml.safe_dump(data))
    return site_dir


def local_command(command: list[str], site_dir, data_dir) -> tuple[list[str], int]:
    args, port = [], 0
    it = iter(command)
    for word in it:
        args.append(word)
        if word == "--host":
            assert next(it) == "0.0.0.0"
            args.append("127.0.0.1")
        elif word == "--port":
            next(it)
            port = free_port()
            args.append(str(port))
        elif word == "--site":
            args.append(next(it).replace("/config", str(site_dir), 1))
        elif word == "--data-dir":
            assert next(it) == "/data"
            args.append(str(data_dir))
    return args, port


def wait_livez(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> str | None:
    """None once /livez answers 200, else the output of the process that exited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return proc.stdout.read()
        try:
            if httpx.get(f"http://127.0.0.1:{port}/livez", timeout=1.0).status_code == 200:
                return None
        except httpx.HTTPError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"no /livez 200 on port {port} after {timeout} s")


def healthcheck(test: list[str], port: int, compose_port: str) -> int:
    assert test[0] == "CMD" and test[1] == "python"
    code = test[3].replace(f"127.0.0.1:{compose_port}/", f"127.0.0.1:{port}/")
    return subprocess.run([sys.executable, *test[2:3], code], capture_output=True, timeout=30).returncode


def service_env(svc: dict, secrets_dir, doc: dict, bus_dir) -> dict[str, str]:
    env = {k: str(v) for k, v in svc.get("environment", {}).items()}
    for s in svc.get("secrets", []):
        if isinstance(s, dict) and s["target"] == "bus_password":  # compose mounts it at /run/secrets/bus_password
            source = doc["secrets"][s["source"]]["file"]
            assert source.startswith("./deploy/bus/main/passwords/"), source
            env["ELDERCARE_BUS_PASSWORD_FILE"] = str(bus_dir / "main" / "passwords" / Path(source).name)
    for f in svc.get("env_file", []):
        assert f == "./deploy/secrets.env"
        env.update(env_file(ROOT / "deploy" / "secrets.env.example"))
        env["ELDERCARE_API_TOKEN"] = "a-random-token-as-the-operator-sets-it-0123456789"  # the example's placeholder is refused at start
    env["ELDERCARE_SECRETS_DIR"] = str(secrets_dir)  # not this machine's /run/secrets
    return env


def test_every_compose_service_starts_as_a_plain_process(tmp_path):
    doc = yaml.safe_load(CHECKED_IN.read_text())
    port = free_port()
    site_dir = local_site(tmp_path, f"tcp/127.0.0.1:{port}")
    bus_dir = tmp_path / "bus"
    r = cli("deploy", "bus-secrets", str(site_dir / "site.yaml"), "--out", str(bus_dir), "--router-dir", str(bus_dir / "main" / "router"),
            "--listen", f"tcp/127.0.0.1:{port}")
    assert r.returncode == 0, r.stderr
    router = RouterProc(bus_dir / "main" / "router" / "router.json5", port)
    secrets_dir = tmp_path / "run-secrets"
    secrets_dir.mkdir()
    services = {n: s for n, s in doc["services"].items() if n != "zenoh"}
    started: dict[str, tuple[subprocess.Popen, int]] = {}

    def start(name: str) -> None:
        args, port = local_command(services[name]["command"], site_dir, tmp_path / f"{name}-data")
        assert port, f"{name}: no --port in {services[name]['command']}"
        started[name] = (eldercare(*args, env=service_env(services[name], secrets_dir, doc, bus_dir)), port)

    try:
        for name in services:
            start(name)
        for name in services:
            for _ in range(3):  # a free port can be taken by another process before the service binds it
                output = wait_livez(started[name][1], started[name][0])
                if output is None or "address already in use" not in output:
                    break
                start(name)
            assert output is None, f"{name} exited with {started[name][0].returncode}:\n{output}"
        ready = {}
        for name, (proc, port) in started.items():
            command = services[name]["command"]
            status = httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=5).status_code
            rc = healthcheck(services[name]["healthcheck"]["test"], port, command[command.index("--port") + 1])
            assert (rc == 0) == (status == 200), f"{name}: healthcheck exit {rc} but /readyz {status}"
            ready[name] = status == 200
        assert ready["alarm"], "alarm is not ready with its router up"
        assert ready["notify"], "notify is not ready with its router up"
        assert not ready["capture-living-cam1"], "a capture whose camera cannot be opened must not be ready"
        assert (tmp_path / "alarm-data" / "alarms.db").exists() and (tmp_path / "notify-data" / "outbox.db").exists()
    finally:
        for proc, _ in started.values():
            stop(proc)
        router.stop()
    assert set(started) == set(services)
