"""A service whose stop hangs ends itself (services.common.stopping): nothing else may be left to kill it."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

HANGING = textwrap.dedent("""
    import time, uvicorn
    from services.common.service import StopLimitedServer

    async def app(scope, receive, send):  # an ASGI app whose lifespan shutdown never returns (a Zenoh close that hangs)
        assert scope["type"] == "lifespan"
        while True:
            message = await receive()
            if message["type"] == "lifespan.startup":
                await send({"type": "lifespan.startup.complete"})
                print("up", flush=True)
            else:
                time.sleep(3600)

    StopLimitedServer(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning"), int(__import__("sys").argv[1])).run()
""")


def _ends_by_alarm(script: str, ready: str, stop: bool) -> None:
    """Run ``script`` (stop limit 1 s) until it prints ``ready``, SIGTERM it if ``stop``: it ends by SIGALRM within 10 s."""
    proc = subprocess.Popen([sys.executable, "-c", script, "1"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert proc.stdout.readline().strip() == ready
        if stop:
            proc.send_signal(signal.SIGTERM)
        started = time.monotonic()
        code = proc.wait(20)
        assert code == -signal.SIGALRM, code
        assert time.monotonic() - started < 10
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


def test_a_service_whose_stop_hangs_ends_itself_after_its_stop_limit():
    _ends_by_alarm(HANGING, "up", stop=True)

TAKEN = textwrap.dedent("""
    import socket, sys, threading, time, uvicorn
    from services.common.service import StopLimitedServer

    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    threading.Thread(target=time.sleep, args=(3600,)).start()  # a thread the interpreter's exit waits for (as a hung runtime's)

    async def app(scope, receive, send):
        while True:
            message = await receive()
            if message["type"] == "lifespan.startup":
                await send({"type": "lifespan.startup.complete"})
            else:
                await send({"type": "lifespan.shutdown.complete"})
                return

    print("starting", flush=True)
    StopLimitedServer(uvicorn.Config(app, host="127.0.0.1", port=taken.getsockname()[1], log_level="critical"), int(sys.argv[1])).run()
""")


def test_a_service_that_cannot_take_its_port_and_then_hangs_on_exit_ends_itself():
    """uvicorn ends a server whose port is taken after its lifespan ran (the bus is open then): an exit that
    hangs there ends too."""
    _ends_by_alarm(TAKEN, "starting", stop=False)


ORPHAN = textwrap.dedent("""
    import os, signal, sys, time
    from services.common.stopping import PARENT_PID_ENV, end_with_parent_from_env

    signal.signal(signal.SIGTERM, lambda *_: None)  # a stop that never begins (its handler would never run)
    assert end_with_parent_from_env(int(sys.argv[1])) is not None
    assert PARENT_PID_ENV not in os.environ  # a process this one starts does not inherit the watch
    print("up", flush=True)
    time.sleep(3600)
""")

PARENT = textwrap.dedent("""
    import os, subprocess, sys, time
    from services.common.stopping import PARENT_PID_ENV
    child = subprocess.Popen([sys.executable, "-c", sys.argv[1], "1"], env={**os.environ, PARENT_PID_ENV: str(os.getpid())},
                             stdout=subprocess.PIPE, text=True)  # no parent-death signal: only the watchdog can end it
    assert child.stdout.readline().strip() == "up"
    print(child.pid, flush=True)
    time.sleep(3600)
""")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (not yet reaped by init) has ended
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][0] != "Z"
    except OSError:
        return False


def test_a_child_of_a_killed_supervisor_ends_itself_even_when_its_stop_never_begins():
    parent = subprocess.Popen([sys.executable, "-c", PARENT, ORPHAN], cwd=ROOT, stdout=subprocess.PIPE, text=True,
                              env={**os.environ, "PYTHONPATH": str(ROOT)})
    child = None
    try:
        child = int(parent.stdout.readline())
        time.sleep(1.5)
        assert _alive(child), "the watchdog must not end a child whose parent lives"
        parent.kill()
        parent.wait(5)
        deadline = time.monotonic() + 10  # poll 0.5 s, then SIGALRM after the 1 s limit
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(child), "a child outlived its killed parent by 10 s"
    finally:
        if parent.poll() is None:
            parent.kill()
        if child and _alive(child):
            os.kill(child, signal.SIGKILL)


def test_no_watchdog_without_a_parent_to_watch(monkeypatch):
    from services.common.stopping import PARENT_PID_ENV, end_with_parent_from_env
    monkeypatch.delenv(PARENT_PID_ENV, raising=False)
    assert end_with_parent_from_env(1) is None
