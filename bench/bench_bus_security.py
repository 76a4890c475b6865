"""The cost of bus security: masks-sized messages through a router with and without it.

    .venv/bin/python bench/bench_bus_security.py [--rate 200] [--seconds 5] [--bytes 1076] [--json FILE]

For each configuration a real router (``eldercare router --config FILE``, a separate process) is
started on 127.0.0.1 from what ``eldercare deploy bus-secrets`` and ``eldercare deploy ca``
generate for the example site; a capture session (``capture.living.cam1``) puts ``--bytes``
payloads (1076 bytes: the mean masks message of docs/BENCHMARKS.md, Capture) on its masks key at
``--rate`` messages per second (200/s: about 13 cameras at 15 fps), and a tracker session
(``tracker.living``) in the same process receives them. Each payload carries its send time
(``perf_counter_ns``, one clock): latency = arrival - send. Router CPU = its process's user+system
time over the run (``/proc/<pid>/stat``), as a percentage of one core.

- ``tcp``: plain TCP, no authentication, no access control (the router as before issue 23);
- ``tcp+auth+acl``: the generated configuration: user/password for every session, access control;
- ``tls``: TLS between the sessions and the router (server certificate from the site's CA), nothing else;
- ``tls+auth+acl``: both.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import zenoh  # noqa: E402

from bus_security.secured import RouterProc, cli, read_json5, write_site  # noqa: E402
from helpers.procs import free_port  # noqa: E402
from services.common.bus import zenoh_config  # noqa: E402
from services.common.config.site import BusConfig  # noqa: E402

MASKS = "eldercare/grandma-flat/living/cam/cam1/masks"
MODES = ("tcp", "tcp+auth+acl", "tls", "tls+auth+acl")


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _router_config(generated: dict, mode: str, port: int, tls: Path) -> dict:
    conf = {k: generated[k] for k in ("mode", "scouting", "adminspace")}
    proto = "tls" if mode.startswith("tls") else "tcp"
    conf["listen"] = {"endpoints": [f"{proto}/127.0.0.1:{port}"]}
    conf["transport"] = {}
    if mode.endswith("auth+acl"):
        conf["transport"]["auth"] = generated["transport"]["auth"]
        conf["access_control"] = generated["access_control"]
    if proto == "tls":
        conf["transport"]["link"] = {"tls": {"listen_certificate": str(tls / "box.pem"), "listen_private_key": str(tls / "box-key.pem")}}
    return conf


def _session(mode: str, port: int, user: str, out: Path, tls: Path) -> zenoh.Session:
    auth = mode.endswith("auth+acl")
    proto = "tls" if mode.startswith("tls") else "tcp"
    host = "localhost" if proto == "tls" else "127.0.0.1"
    conf = zenoh_config(BusConfig(mode="client", connect=[f"{proto}/{host}:{port}"], user=user if auth else None,
                                  password_file=str(out / "main" / "passwords" / user) if auth else None))
    if proto == "tls":
        conf.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(tls / "ca.pem")))
    return zenoh.open(conf)


def run_mode(mode: str, tmp: Path, out: Path, generated: dict, rate: float, seconds: float, size: int) -> dict:
    tls = out / "main" / "router" / "tls"
    port = free_port()
    config = tmp / f"router-{mode}.json5"
    config.write_text(json.dumps(_router_config(generated, mode, port, tls)))
    router = RouterProc(config, port)
    lat: list[float] = []
    lock = threading.Lock()

    def on(sample: zenoh.Sample) -> None:
        now = time.perf_counter_ns()
        sent = int.from_bytes(sample.payload.to_bytes()[:8], "little")
        with lock:
            lat.append((now - sent) / 1e6)
    try:
        with _session(mode, port, "tracker.living", out, tls) as tracker, _session(mode, port, "capture.living.cam1", out, tls) as capture:
            tracker.declare_subscriber("eldercare/grandma-flat/living/cam/*/masks", on)
            pub = capture.declare_publisher(MASKS, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.DATA)
            deadline = time.monotonic() + 10
            while not pub.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.05)
            body = os.urandom(size - 8)
            for _ in range(50):  # warm-up, not counted
                pub.put(time.perf_counter_ns().to_bytes(8, "little") + body)
                time.sleep(1 / rate)
            time.sleep(0.3)
            with lock:
                lat.clear()
            cpu0, t0 = _cpu_s(router.proc.pid), time.monotonic()
            n = int(rate * seconds)
            for i in range(n):
                target = t0 + i / rate
                delay = target - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                pub.put(time.perf_counter_ns().to_bytes(8, "little") + body)
            time.sleep(0.5)
            wall, cpu = time.monotonic() - t0, _cpu_s(router.proc.pid) - cpu0
    finally:
        router.stop()
    with lock:
        got = sorted(lat)
    q = statistics.quantiles(got, n=100) if len(got) > 2 else [float("nan")] * 99
    return {"mode": mode, "sent": n, "received": len(got), "latency_ms_median": round(statistics.median(got), 3) if got else None,
            "latency_ms_p95": round(q[94], 3), "latency_ms_p99": round(q[98], 3), "router_cpu_pct": round(100 * cpu / wall, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=200.0, help="messages per second (default %(default)s)")
    ap.add_argument("--seconds", type=float, default=5.0, help="measured seconds per configuration (default %(default)s)")
    ap.add_argument("--bytes", type=int, default=1076, help="payload size (default %(default)s: a mean masks message)")
    ap.add_argument("--json", metavar="FILE", help="also write the results here")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        site = write_site(tmp, 7447)
        out = tmp / "bus"
        for cmd in (["deploy", "bus-secrets", str(site), "--out", str(out), "--router-dir", str(out / "main" / "router")],
                    ["deploy", "ca", str(site), "--out", str(out), "--san", "DNS:localhost,IP:127.0.0.1", "--days", "2"]):
            r = cli(*cmd)
            if r.returncode != 0:
                print(r.stderr, file=sys.stderr)
                return 2
        generated = read_json5(out / "main" / "router" / "router.json5")
        results = [run_mode(m, tmp, out, generated, args.rate, args.seconds, args.bytes) for m in MODES]
    print(f"{args.bytes}-byte messages at {args.rate:g}/s for {args.seconds:g} s, capture -> router -> tracker on 127.0.0.1")
    print(f"{'configuration':<14} {'received':>9} {'median ms':>10} {'p95 ms':>8} {'p99 ms':>8} {'router CPU':>11}")
    for r in results:
        print(f"{r['mode']:<14} {r['received']:>5}/{r['sent']:<4} {r['latency_ms_median']:>9} {r['latency_ms_p95']:>8} "
              f"{r['latency_ms_p99']:>8} {r['router_cpu_pct']:>10}%")
    if args.json:  # one more run beside the earlier ones (bench/report.py renders them all)
        path = Path(args.json)
        doc = json.loads(path.read_text()) if path.is_file() else {"section": "bus_security", "runs": []}
        doc["command"] = ".venv/bin/python bench/bench_bus_security.py " + " ".join(argv if argv is not None else sys.argv[1:])
        doc["runs"].append({"rate": args.rate, "seconds": args.seconds, "bytes": args.bytes, "date": time.strftime("%Y-%m-%d"),
                            "load_avg": f"{os.getloadavg()[0]:.1f}", "results": results})
        path.write_text(json.dumps(doc, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
