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
