"""A service that cannot work refuses to start with one clear line and exit status 2: weak or
placeholder tokens, a token file that is not there, a store that is corrupt or cannot be written."""
from __future__ import annotations

import os
import resource
import subprocess
from pathlib import Path

import pytest

from helpers.procs import ROOT, eldercare
from services.common.secrets import token_problem

from .conftest import TOKEN, service_site

EXAMPLE_SECRETS = ROOT / "deploy" / "secrets.env.example"


def placeholder() -> str:
    for line in EXAMPLE_SECRETS.read_text().splitlines():
        if line.startswith("ELDERCARE_API_TOKEN="):
            return line.split("=", 1)[1]
    raise AssertionError("deploy/secrets.env.example has no ELDERCARE_API_TOKEN")


def start(service: str, site: Path, env: dict[str, str], **kw) -> tuple[int, str]:
    base = {"ELDERCARE_SECRETS_DIR": str(site.parent / "no-secrets"), "ELDERCARE_API_TOKEN": "", "ELDERCARE_API_TOKEN_FILE": ""}
    proc = eldercare(service, "--site", str(site), env={**base, **env}, **kw)
    try:
        out, _ = proc.communicate(timeout=40)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"{service} started instead of refusing:\n{out}")
    return proc.returncode, out


@pytest.mark.parametrize("service", ["alarm", "notify"])
@pytest.mark.parametrize("token, message", [
    (placeholder(), "is the placeholder of deploy/secrets.env.example"),
    ("short-but-not-empty", "has 19 characters; at least 32 are needed"),
])
def test_a_weak_token_is_refused_at_start(tmp_path, router, service, token, message):
    rc, out = start(service, service_site(tmp_path, router), {"ELDERCARE_API_TOKEN": token})
    assert rc == 2, out
    assert message in out and "Traceback" not in out
    assert token not in out  # the message says what is wrong, never the value


@pytest.mark.parametrize("service", ["alarm", "notify"])
def test_a_token_file_that_is_not_there_is_a_clear_startup_error(tmp_path, router, service):
    missing = tmp_path / "secrets" / "api_token"
    rc, out = start(service, service_site(tmp_path, router), {"ELDERCARE_API_TOKEN_FILE": str(missing)})
    assert rc == 2, out
    assert f"ELDERCARE_API_TOKEN_FILE points to {missing}, which cannot be read" in out and "Traceback" not in out


def test_placeholders_and_short_tokens_are_refused_and_a_random_one_is_not(monkeypatch):
    monkeypatch.delenv("ELDERCARE_API_TOKEN_FILE", raising=False)
    for value in (placeholder(), "change-me", "CHANGE-ME-please-to-something-long-enough", "x" * 31):
        monkeypatch.setenv("ELDERCARE_API_TOKEN", value)
        assert token_problem("api_token"), value
    monkeypatch.setenv("ELDERCARE_API_TOKEN", TOKEN)
    assert token_problem("api_token") is None


def alarms_db(site: Path) -> Path:
    return site.parent / "data" / "alarms.db"


def test_a_corrupt_alarm_store_names_the_file_and_exits_2(tmp_path, router):
    site = service_site(tmp_path, router)
    db = alarms_db(site)
    db.parent.mkdir(parents=True)
    db.write_bytes(b"this is not a database, it is a shopping list\n" * 200)
    rc, out = start("alarm", site, {"ELDERCARE_API_TOKEN": TOKEN})
    assert rc == 2, out
    assert f"alarm store {db}: file is not a database" in out and "Traceback" not in out


def test_an_alarm_store_that_cannot_be_created_names_the_path_and_exits_2(tmp_path, router):
    site = service_site(tmp_path, router)
    (tmp_path / "data").write_text("a file where the data directory should be")
    rc, out = start("alarm", site, {"ELDERCARE_API_TOKEN": TOKEN})
    assert rc == 2, out
    assert f"alarm store {alarms_db(site)}" in out and "Traceback" not in out


@pytest.mark.parametrize("service, name", [("alarm", "alarm store"), ("notify", "outbox")])
def test_a_store_on_a_disk_that_takes_no_write_names_the_file_and_exits_2(tmp_path, router, service, name):
    site = service_site(tmp_path, router)

    def full_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.RLIM_INFINITY))
    rc, out = start(service, site, {"ELDERCARE_API_TOKEN": TOKEN}, preexec_fn=full_disk)
    assert rc == 2, out
    file = "alarms.db" if service == "alarm" else "outbox.db"
    assert f"{name} {site.parent / 'data' / file}" in out and "Traceback" not in out


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through file permissions (the RLIMIT_FSIZE test covers root)")
def test_a_read_only_alarm_store_names_the_file_and_exits_2(tmp_path, router):
    site = service_site(tmp_path, router)
    db = alarms_db(site)
    db.parent.mkdir(parents=True)
    import sqlite3
    sqlite3.connect(db).execute("CREATE TABLE x (y)").connection.commit()
    db.chmod(0o444)
    db.parent.chmod(0o555)
    try:
        rc, out = start("alarm", site, {"ELDERCARE_API_TOKEN": TOKEN})
    finally:
        db.parent.chmod(0o755)
    assert rc == 2, out
    assert f"alarm store {db}" in out and "Traceback" not in out
