"""A separate OS process on the bus: ``pub`` sends typed status messages, ``sub`` prints what arrives.

On the test router (access control on) ``pub`` speaks as the living room's first camera
(``capture.living.cam1``: its status, and garbage on its camera-state key) and ``sub`` as the
``operator``, who may hear both; each with its password file from the router's passwords directory.
"""
import sys
import time
from pathlib import Path

from services.common import keys
from services.common.bus import Bus
from services.common.config.site import BusConfig
from services.common.messages import ServiceStatus

SITE, USERS = "grandma-flat", {"pub": "capture.living.cam1", "sub": "operator"}


def main(role: str, endpoint: str, seconds: float, passwords: str) -> None:
    user = USERS[role]
    bus = Bus(BusConfig(mode="client", connect=[endpoint], user=user, password_file=str(Path(passwords) / user)), role)
    bus.open()
    key, garbage = keys.status(SITE, "capture", "living.cam1"), keys.camera_state(SITE, "living", "cam1")
    if role == "sub":
        bus.subscribe(key, lambda k, m: print(f"got {m.seq} {m.service} {m.details['n']}", flush=True), ServiceStatus)
        bus.subscribe(garbage, lambda k, m: None, ServiceStatus)
        print("ready", flush=True)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(0.5)
            print(f"stats rejected={bus.rejected_total}", flush=True)
    else:
        seq = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            seq += 1
            bus.publish(key, ServiceStatus(service="peer", instance="one", details={"n": seq * 10}, seq=seq, src="pub"))
            bus.publish(garbage, b"not a message at all")
            time.sleep(0.05)
    bus.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4])
