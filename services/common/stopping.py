"""A stop that hangs is ended: every service process and the router end themselves a while after a stop signal.

Closing a Zenoh session (and the runtime's threads at the interpreter's exit) has at times not returned.
Under docker or the demo's supervisor something SIGKILLs such a process in the end (docker stop after 10 s,
the demo after 8 s), but when the supervisor itself was killed nothing would: a demo SIGKILLed on a loaded
machine once left a child that had not exited 30 s after its parent-death SIGTERM.  So on a stop signal the
process arms SIGALRM with its default action, which ends it even inside zenoh; a service whose server
ends otherwise (its port taken, after the lifespan opened the bus) arms it for its exit too.  Nothing is
lost by that: the alarm store, the outboxes and the notification log are durable, and a restart takes up
what was due.

Imports nothing heavy: the router uses it too (``services.common.routercli``).
"""
from __future__ import annotations

import signal
import threading

ROUTER_STOP_LIMIT_S = 5  # a stopped router has nothing of its own to finish
SERVICE_STOP_LIMIT_S = 8  # a service's stop joins its workers and closes its session; as the demo waits before SIGKILL


def end_if_stop_hangs(limit_s: int) -> bool:
    """As a stop begins: the process ends (SIGALRM's default action) if it is still alive ``limit_s`` seconds
    later.  Only the main thread can set a signal's action: elsewhere (a server run in a test's thread) nothing
    is armed.  Returns whether it was."""
    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(max(1, int(limit_s)))
    return True
