"""Notify latency: a confirmed alarm event on the bus -> the first request at (fake) Twilio.

    .venv/bin/python bench/bench_notify.py [--alarms 30] [--interval 0.3]

Starts a real Zenoh router, the fake Twilio of the tests (tests/helpers/fake_twilio.py) and the
real ``eldercare notify`` process, then publishes ``--alarms`` confirmed fall alarms (each a
new alarm id) and measures, for each, the time from just before ``publish`` to the arrival of
the first Twilio request (the SMS or the call of step 0). Both clocks are this machine's
``time.time()``. Target: <= 1 s.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from helpers.fake_twilio import FakeTwilio  # noqa: E402
from helpers.procs import Router, eldercare, free_port, stop  # noqa: E402
from notify.conftest import fall, site_data, write_site  # noqa: E402
from notify.harness import AlarmApiStub, Publisher, wait_subscribed  # noqa: E402


def measure(alarms: int = 30, interval: float = 0.3) -> dict:
    """Latencies (ms) from publishing a confirmed alarm to the first Twilio request: median, p95, max."""
    router = Router(free_port())
    router.start()
    with tempfile.TemporaryDirectory() as tmp, FakeTwilio() as fake, AlarmApiStub() as alarm_api:
        port = free_port()
        data = site_data(Path(tmp), twilio_base_url=fake.url, public_base_url=f"http://127.0.0.1:{port}", alarm_api_url=alarm_api.url)
        data["bus"] = {"mode": "client", "connect": [router.endpoint]}
        data["services"]["notify"] = {"host": "127.0.0.1", "port": port}
        data["escalation"] = {"step_timeout_s": 3600, "max_rounds": 1}
        env = {"ELDERCARE_TWILIO_ACCOUNT_SID": fake.account_sid, "ELDERCARE_TWILIO_AUTH_TOKEN": fake.auth_token,
               "ELDERCARE_SECRETS_DIR": str(Path(tmp) / "none")}
        log = open(Path(tmp) / "notify.log", "w")
        proc = eldercare("notify", "--site", str(write_site(Path(tmp), data)), env=env, stdout=log)
        pub = Publisher(router)
        try:
            wait_subscribed(f"http://127.0.0.1:{port}")
            pub.publish_until(fall("confirmed", "warm-up"), lambda: fake.requests)  # routes are in place
            latencies = []
            for i in range(alarms):
                alarm_id = f"bench-{i}"
                t0 = time.time()
                pub.publish(fall("confirmed", alarm_id))
                deadline = time.monotonic() + 10
                first = None
                while first is None and time.monotonic() < deadline:
                    hits = [r.t for r in fake.posts() if f"alarm={alarm_id}&" in r.params.get("Twiml", "")
                            or f"/maps/{alarm_id}.png" in r.params.get("MediaUrl", "")]
                    first = min(hits) if hits else None
                    time.sleep(0.002)
                if first is None:
                    raise RuntimeError(f"alarm {alarm_id}: no Twilio request within 10 s")
                latencies.append(first - t0)
                time.sleep(interval)
        finally:
            pub.close()
            stop(proc)
            router.stop()
    ms = sorted(x * 1000 for x in latencies)
    p95 = ms[min(len(ms) - 1, int(round(0.95 * (len(ms) - 1))))]
    return {"alarms": len(ms), "median_ms": round(statistics.median(ms), 1), "p95_ms": round(p95, 1), "max_ms": round(ms[-1], 1),
            "latencies_ms": [round(x, 2) for x in ms]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--alarms", type=int, default=30)
    ap.add_argument("--interval", type=float, default=0.3, help="seconds between alarms")
    args = ap.parse_args()
    try:
        r = measure(args.alarms, args.interval)
    except RuntimeError as e:
        raise SystemExit(str(e))
    print(f"confirmed alarm -> first Twilio request, {r['alarms']} alarms: median {r['median_ms']:.1f} ms, "
          f"p95 {r['p95_ms']:.1f} ms, max {r['max_ms']:.1f} ms (target <= 1000 ms)")


if __name__ == "__main__":
    main()
