"""A separate OS process on the bus: ``pub`` sends typed status messages, ``sub`` prints what arrives."""
import sys
import time

from services.common.bus import Bus
from services.common.config.site import BusConfig
from services.common.messages import ServiceStatus


def main(role: str, endpoint: str, seconds: float) -> None:
    bus = Bus(BusConfig(mode="client", connect=[endpoint]), role)
    bus.open()
    key = "eldercare/test/status/peer/one"
    if role == "sub":
        bus.subscribe(key, lambda k, m: print(f"got {m.seq} {m.service} {m.details['n']}", flush=True), ServiceStatus)
        bus.subscribe("eldercare/test/garbage", lambda k, m: None, ServiceStatus)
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
            bus.publish("eldercare/test/garbage", b"not a message at all")
            time.sleep(0.05)
    bus.close()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]))
