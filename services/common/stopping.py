"""A stop that hangs is ended: every service process and the router end themselves a while after a stop signal.

Closing a Zenoh session (and the runtime's threads at the interpreter's exit) has at times not returned.
Under docker or the demo's supervisor something SIGKILLs such a process in the end (docker stop after 10 s,
the demo after 8 s), but when the supervisor itself was killed nothing would: a demo SIGKILLed on a loaded
machine once left a child that had not exited 30 s after its parent-death SIGTERM.  So on a stop signal the
process arms SIGALRM with its default action, which ends it even inside zenoh; a service whose server
ends otherwise (its port taken, after the lifespan opened the bus) arms it for its exit too.  Nothing is
lost by that: the alarm store, the outboxes and the notification log are durable, and a restart takes up
what was due.

A process whose stop never begins is ended too: the handler that arms SIGALRM is Python code, which runs
only when the main thread is back in the interpreter, and a main thread blocked in native code (a Zenoh
call that does not return) never runs it.  A child of the demo is told its supervisor's pid
(``ELDERCARE_PARENT_PID``); a watchdog thread that sees its parent gone (reparented: the supervisor died)
sends the process SIGTERM (in case the parent-death signal was lost), arms SIGALRM from its own thread and,
should even that not end it, exits the process itself a second later.

Imports nothing heavy: the router uses it too (``services.common.routercli``).
"""
from __future__ import annotations

import os
import signal
import threading
import time

ROUTER_STOP_LIMIT_S = 5  # a stopped router has nothing of its own to finish
SERVICE_STOP_LIMIT_S = 8  # a service's stop joins its workers and closes its session; as the demo waits before SIGKILL
PARENT_PID_ENV = "ELDERCARE_PARENT_PID"  # set by the demo's supervisor for its children
ORPHAN_POLL_S = 0.5


def end_if_stop_hangs(limit_s: int) -> bool:
    """As a stop begins: the process ends (SIGALRM's default action) if it is still alive ``limit_s`` seconds
    later.  Only the main thread can set a signal's action: elsewhere (a server run in a test's thread) nothing
    is armed.  Returns whether it was."""
    if threading.current_thread() is not threading.main_thread():
        return False
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.alarm(max(1, int(limit_s)))
    return True


def end_with_parent(parent_pid: int, limit_s: int, poll_s: float = ORPHAN_POLL_S) -> threading.Thread | None:
    """Start the watchdog: once this process's parent is no longer ``parent_pid``, SIGTERM this process and
    end it ``limit_s`` seconds later whatever its main thread is doing.  Call it from the main thread (it sets
    SIGALRM's default action).  Returns the thread, or None when the parent is already gone (the process ends
    at once, as its parent-death signal would have ended it)."""
    if os.getppid() != parent_pid:
        os._exit(1)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGALRM, signal.SIG_DFL)

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        limit = max(1, int(limit_s))
        signal.alarm(limit)  # alarm(2) may be called from any thread; its default action ends the process
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(limit + 1)
        os._exit(1)

    thread = threading.Thread(target=watch, name="end-with-parent", daemon=True)
    thread.start()
    return thread


def end_with_parent_from_env(limit_s: int) -> threading.Thread | None:
    """The watchdog for a child of the demo (``ELDERCARE_PARENT_PID`` set); nothing for any other process."""
    value = os.environ.pop(PARENT_PID_ENV, "").strip()  # not inherited: a process this one starts has another parent
    if not value:
        return None
    try:
        parent = int(value)
    except ValueError:
        raise SystemExit(f"{PARENT_PID_ENV}={value!r} is not a process id")
    return end_with_parent(parent, limit_s)
