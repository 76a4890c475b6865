"""A real Mosquitto broker for the tests: 127.0.0.1 on a free port, a password file, no persistence.

Debian's ``mosquitto`` (``.ci/run`` installs it). The tests that need it skip, naming the
missing binary, only where it is not installed.
"""
from __future__ import annotations

import getpass
import json
import os
import shutil
import subprocess
import threading
import time
from pathlib import Path

import paho.mqtt.client as paho

from helpers.procs import free_port, stop, wait_port

MOSQUITTO = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if os.path.exists("/usr/sbin/mosquitto") else None)
MOSQUITTO_PASSWD = shutil.which("mosquitto_passwd")
MISSING = None if MOSQUITTO and MOSQUITTO_PASSWD else (
    "Debian's mosquitto is not installed (no mosquitto / mosquitto_passwd binary): apt-get install mosquitto, as .ci/run does")
USER, PASSWORD = "eldercare", "broker-secret-7f3a"


class Mosquitto:
    """``start()``/``stop()``/``restart()`` a broker that takes only ``USER``/``PASSWORD`` (and ``ha``/``ha-pass``)."""

    def __init__(self, workdir: Path, tls: bool = False):
        self.dir = Path(workdir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.ca = make_certificates(self.dir) if tls else None
        self.proc: subprocess.Popen | None = None
        passwd = self.dir / "passwd"
        subprocess.run([MOSQUITTO_PASSWD, "-b", "-c", str(passwd), USER, PASSWORD], check=True, capture_output=True)
        subprocess.run([MOSQUITTO_PASSWD, "-b", str(passwd), "ha", "ha-pass"], check=True, capture_output=True)
        passwd.chmod(0o600)
        self.conf = self.dir / "mosquitto.conf"
        self.conf.write_text("\n".join([
            f"listener {self.port} 127.0.0.1",
            "allow_anonymous false",
            f"password_file {passwd}",
            "persistence false",
            f"user {getpass.getuser()}",  # as root it would switch to user mosquitto, who cannot read the file
            "log_dest stdout",
            "log_type error",
            "log_type warning",
            "log_type notice",
            *([f"cafile {self.ca}", f"certfile {self.dir / 'server.pem'}", f"keyfile {self.dir / 'server.key'}"] if tls else []),
            "",
        ]))
        self.log = self.dir / "mosquitto.log"

    def start(self) -> "Mosquitto":
        out = open(self.log, "a")
        self.proc = subprocess.Popen([MOSQUITTO, "-c", str(self.conf)], stdout=out, stderr=subprocess.STDOUT)
        out.close()
        wait_port(self.port, 10)
        return self

    def stop(self) -> None:
        if self.proc is not None:
            stop(self.proc)
            self.proc = None

    def restart(self, down_s: float = 1.0) -> None:
        self.stop()
        time.sleep(down_s)
        self.start()


def make_certificates(d: Path) -> Path:
    """A throw-away CA and a server certificate for 127.0.0.1 signed by it (openssl); returns the CA file."""
    def run(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=d, check=True, capture_output=True)
    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", "ca.key", "-out", "ca.pem", "-days", "2", "-subj", "/CN=eldercare test CA")
    run("req", "-newkey", "rsa:2048", "-nodes", "-keyout", "server.key", "-out", "server.csr", "-subj", "/CN=127.0.0.1")
    (d / "san.ext").write_text("subjectAltName=IP:127.0.0.1\n")
    run("x509", "-req", "-in", "server.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-out", "server.pem",
        "-days", "2", "-extfile", "san.ext")
    return d / "ca.pem"


class Listener:
    """A test's own MQTT client (as Home Assistant is one): every message on ``#``, the latest per topic."""

    def __init__(self, port: int, user: str = "ha", password: str = "ha-pass"):
        self.port = port
        self.latest: dict[str, bytes] = {}
        self.retained: dict[str, bool] = {}
        self.all: list[tuple[str, bytes]] = []
        self.lock = threading.Lock()
        self.connected = threading.Event()
        self.client = paho.Client(paho.CallbackAPIVersion.VERSION2, client_id=f"test-ha-{port}-{id(self)}")
        self.client.username_pw_set(user, password)
        self.client.reconnect_delay_set(1, 2)
        self.client.on_connect = self._on_connect
        self.client.on_message = self._on_message
        self.client.on_disconnect = lambda *a: self.connected.clear()
        self.client.connect_async("127.0.0.1", port, keepalive=10)
        self.client.loop_start()
        if not self.connected.wait(10):
            raise TimeoutError(f"the test client could not connect to 127.0.0.1:{port}")

    def _on_connect(self, client, userdata, flags, reason_code, properties):
        if not reason_code.is_failure:
            client.subscribe("#", qos=1)
            self.connected.set()

    def _on_message(self, client, userdata, msg):
        with self.lock:
            self.latest[msg.topic] = msg.payload
            self.retained[msg.topic] = bool(msg.retain)
            self.all.append((msg.topic, msg.payload))

    def get(self, topic: str) -> str | None:
        with self.lock:
            v = self.latest.get(topic)
        return None if v is None else v.decode()

    def json(self, topic: str):
        v = self.get(topic)
        return None if v is None else json.loads(v)

    def topics(self, prefix: str = "") -> list[str]:
        with self.lock:
            return sorted(t for t in self.latest if t.startswith(prefix))

    def forget(self) -> None:
        with self.lock:
            self.latest.clear()
            self.retained.clear()

    def publish(self, topic: str, payload: str, retain: bool = False) -> None:
        self.client.publish(topic, payload, qos=1, retain=retain).wait_for_publish(5)

    def close(self) -> None:
        self.client.loop_stop()
        self.client.disconnect()
