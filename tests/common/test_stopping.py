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


def test_a_service_whose_stop_hangs_ends_itself_after_its_stop_limit():
    proc = subprocess.Popen([sys.executable, "-c", HANGING, "1"], cwd=ROOT, stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    try:
        assert proc.stdout.readline().strip() == "up"
        proc.send_signal(signal.SIGTERM)
        started = time.monotonic()
        code = proc.wait(20)
        assert code == -signal.SIGALRM, code
        assert time.monotonic() - started < 10
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
