"""The Zenoh router configurations of deploy/zenoh/, run by the same Zenoh release as the image.

``zenoh.Config.from_file`` is the configuration parser of zenohd (it rejects unknown keys), and
a session opened in router mode runs the router code of zenohd; so these tests run the files
as the ``eclipse/zenoh`` container would, with only the listen/connect addresses and the
certificate paths moved to 127.0.0.1 and a temporary directory.
"""
from __future__ import annotations

import json
import shutil
import socket
import subprocess
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import pytest
import zenoh

from helpers.procs import free_port

from .spec import ROOT

ZENOH_DIR = ROOT / "deploy" / "zenoh"
TRACKS = "eldercare/flat/living/tracks"
MASKS = "eldercare/flat/living/cam/cam1/masks"
COLOUR = "eldercare/flat/living/colour"


def load(name: str) -> zenoh.Config:
    return zenoh.Config.from_file(str(ZENOH_DIR / name))


def client(port: int) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    return zenoh.open(conf)


def wait_for(pred, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.05)
    return pred()


class Received:
    def __init__(self, session: zenoh.Session, key: str):
        self.keys: list[str] = []
        self.lock = threading.Lock()
        self.sub = session.declare_subscriber(key, self._on)

    def _on(self, sample: zenoh.Sample) -> None:  # Zenoh's thread: record only
        with self.lock:
            self.keys.append(str(sample.key_expr))

    def has(self, key: str, times: int = 1) -> bool:
        with self.lock:
            return self.keys.count(key) >= times


def openssl(*args: str, cwd: Path) -> None:
    assert shutil.which("openssl"), "the TLS tests need the openssl command (Debian package openssl)"
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=30)


def make_ca(d: Path, name: str) -> None:
    openssl("req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-days", "2",
            "-subj", f"/CN={name}", "-keyout", f"{name}-key.pem", "-out", f"{name}.pem", cwd=d)


def make_box_cert(d: Path, box: str, ca: str) -> None:
    """A box's certificate as docs/DEPLOY.md makes it (common name = box name), for 127.0.0.1."""
    (d / "ext.cnf").write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nextendedKeyUsage=serverAuth,clientAuth\n")
    openssl("req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-subj", f"/CN={box}",
            "-keyout", f"{box}-key.pem", "-out", f"{box}.csr", cwd=d)
    openssl("x509", "-req", "-in", f"{box}.csr", "-CA", f"{ca}.pem", "-CAkey", f"{ca}-key.pem", "-CAcreateserial",
            "-days", "2", "-extfile", "ext.cnf", "-out", f"{box}.pem", cwd=d)


def tls_router(certs: Path, box: str, ca: str, tcp: int, tls: int, dial: int | None) -> zenoh.Session:
    """router-tls.json5 for one box: its addresses on 127.0.0.1, its certificate files under ``certs``."""
    conf = load("router-tls.json5")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{tcp}", f"tls/127.0.0.1:{tls}"]))
    conf.insert_json5("connect/endpoints", json.dumps([f"tls/localhost:{dial}"] if dial else []))
    tls_conf = json.loads(conf.get_json("transport/link/tls"))
    for key in ("root_ca_certificate", "listen_certificate", "listen_private_key", "connect_certificate", "connect_private_key"):
        name = Path(tls_conf[key]).name.replace("box", box).replace("ca.pem", f"{ca}.pem")
        conf.insert_json5(f"transport/link/tls/{key}", json.dumps(str(certs / name)))
    return zenoh.open(conf)


@pytest.mark.parametrize("name", ["router.json5", "router-tls.json5"])
def test_router_configuration_is_accepted_by_zenoh(name):
    conf = load(name)
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False


def test_zenoh_rejects_a_misspelt_key(tmp_path):
    bad = tmp_path / "router.json5"
    bad.write_text((ZENOH_DIR / "router.json5").read_text().replace("scouting:", "scoutin:"))
    with pytest.raises(zenoh.ZError, match="scoutin"):
        zenoh.Config.from_file(str(bad))


def test_box_router_carries_messages_between_its_services():
    port = free_port()
    conf = load("router.json5")
    assert json.loads(conf.get_json("listen/endpoints")) == ["tcp/0.0.0.0:7447"]
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    with zenoh.open(conf), client(port) as alarm, client(port) as tracker:
        got = Received(alarm, "eldercare/**")
        assert wait_for(lambda: (tracker.put(TRACKS, b"t"), got.has(TRACKS))[1])


def test_eldercare_router_runs_the_box_configuration_and_stops_cleanly_on_sigterm(tmp_path):
    """The compose service zenoh: `eldercare router --config /etc/zenoh/router.json5` (here on 127.0.0.1)."""
    port = free_port()
    conf = tmp_path / "router.json5"
    conf.write_text((ZENOH_DIR / "router.json5").read_text().replace("tcp/0.0.0.0:7447", f"tcp/127.0.0.1:{port}"))
    proc = subprocess.Popen([str(ROOT / ".venv" / "bin" / "eldercare"), "router", "--config", str(conf)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert wait_for(lambda: _accepts(port), 20), "eldercare router did not listen"
        with client(port) as alarm, client(port) as tracker:
            got = Received(alarm, "eldercare/**")
            assert wait_for(lambda: (tracker.put(TRACKS, b"t"), got.has(TRACKS))[1], 20)
        proc.terminate()  # docker stop
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert f"listening on tcp/127.0.0.1:{port}" in out
    finally:
        if proc.poll() is None:
            proc.kill()


def _accepts(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=1).close()
        return True
    except OSError:
        return False


@pytest.mark.parametrize("text, says", [("{ mode: 'router', listen: { endpionts: [] } }", "not a usable Zenoh router configuration"),
                                         ("{ mode: 'client' }", "mode is 'client'")])
def test_eldercare_router_names_what_is_wrong_with_its_configuration(tmp_path, text, says):
    conf = tmp_path / "bad.json5"
    conf.write_text(text)
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "eldercare"), "router", "--config", str(conf)], capture_output=True, text=True, timeout=30)
    assert proc.returncode == 2 and says in proc.stderr and str(conf) in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_router_command_starts_without_the_services_heavy_imports():
    from services.common.routercli import is_router_command
    assert is_router_command(["router", "--config", "x"]) and is_router_command(["--log-level", "DEBUG", "router"])
    assert is_router_command(["--log-level=DEBUG", "router"]) and not is_router_command(["alarm", "--site", "router"])
    code = "import sys; from services.cli import main; main(['router', '--help'])"
    proc = subprocess.run([str(ROOT / ".venv" / "bin" / "python"), "-X", "importtime", "-c", code], capture_output=True, text=True, timeout=30)
    assert "--config FILE" in proc.stdout
    assert " cv2" not in proc.stderr and " numpy" not in proc.stderr


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("tls")
    make_ca(d, "ca")
    make_ca(d, "other-ca")
    make_box_cert(d, "box-main", "ca")
    make_box_cert(d, "box-bedroom", "ca")
    make_box_cert(d, "box-stranger", "other-ca")
    return d


def test_linked_boxes_share_tracks_but_masks_and_colour_stay_on_their_box(certs):
    main_tcp, main_tls, bed_tcp, bed_tls = (free_port() for _ in range(4))
    with ExitStack() as stack:
        stack.enter_context(tls_router(certs, "box-main", "ca", main_tcp, main_tls, dial=None))
        bedroom = stack.enter_context(tls_router(certs, "box-bedroom", "ca", bed_tcp, bed_tls, dial=main_tls))
        assert wait_for(lambda: len(list(bedroom.info.routers_zid())) == 1), "the bedroom box did not link to the main box"
        alarm = stack.enter_context(client(main_tcp))  # a service of the main box
        capture = stack.enter_context(client(bed_tcp))  # services of the bedroom box
        local = Received(stack.enter_context(client(bed_tcp)), "eldercare/**")
        remote = Received(alarm, "eldercare/**")
        assert wait_for(lambda: (capture.put(TRACKS, b"t"), remote.has(TRACKS))[1]), "tracks did not cross the link"
        for key in (MASKS, COLOUR):
            capture.put(key, b"m")
        assert wait_for(lambda: local.has(MASKS) and local.has(COLOUR)), "masks must still reach the box's own tracker"
        capture.put(TRACKS, b"after")  # published after the masks: once it arrives, the masks would have too
        assert wait_for(lambda: remote.has(TRACKS, times=2))
        time.sleep(0.2)
        assert not remote.has(MASKS) and not remote.has(COLOUR)


def test_a_box_without_a_certificate_of_the_homes_ca_cannot_link(certs):
    main_tcp, main_tls, s_tcp, s_tls = (free_port() for _ in range(4))
    with ExitStack() as stack:
        main = stack.enter_context(tls_router(certs, "box-main", "ca", main_tcp, main_tls, dial=None))
        # the stranger trusts the home's CA (so it would accept the main box) but its own certificate is not from it
        stranger = tls_router(certs, "box-stranger", "ca", s_tcp, s_tls, dial=main_tls)
        stack.enter_context(stranger)
        time.sleep(2.0)
        assert list(main.info.routers_zid()) == [] and list(stranger.info.routers_zid()) == []
