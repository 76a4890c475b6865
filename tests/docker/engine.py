"""The Docker engine, the compose tool and the eldercare image of tests/docker, built once per content.

Images are tagged by the hash of what goes into them, so a test run builds only what changed:

- the base: ``eldercare-base:<hash of deploy/base-image.sh>`` (Debian 12 and its Python 3.11,
  debootstrapped and imported: no registry needed), or ``$ELDERCARE_DOCKER_BASE`` (e.g.
  ``python:3.11-slim`` on a machine that can pull it);
- the wheelhouse ``deploy/wheels/`` (``deploy/wheels.sh``), refilled when pyproject.toml changed;
- the image: ``eldercare-test:<hash of the Dockerfile, the build context and the base's id>``,
  built with ``PIP_NO_INDEX=1`` (build containers here reach no package index).

The first build on a clean machine takes two to three minutes (docs/DEPLOY.md); ``eldercare-test``
images built hours before are removed when a new one is built, so the disk does not fill up.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BASE_SCRIPT = ROOT / "deploy" / "base-image.sh"
WHEELS = ROOT / "deploy" / "wheels"
WHEELS_STAMP = WHEELS / ".pyproject.sha256"
TEST_REPO = "eldercare-test"
CONTEXT = ["pyproject.toml", "README.md", "LICENSE", "deploy/install.sh", "deploy/Dockerfile", ".dockerignore"]


class EngineMissing(Exception):
    """No Docker engine answers here, or no compose tool: the reason is the message."""


def run(*args: str, timeout: float = 120, check: bool = True, cwd: Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    proc = subprocess.run(list(args), capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)
    if check and proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} exited {proc.returncode}:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def compose_command() -> list[str]:
    """``docker compose`` (the plugin) where it exists, else Debian's ``docker-compose``."""
    if shutil.which("docker") and run("docker", "compose", "version", check=False, timeout=20).returncode == 0:
        return ["docker", "compose"]
    if shutil.which("docker-compose") and run("docker-compose", "version", check=False, timeout=20).returncode == 0:
        return ["docker-compose"]
    raise EngineMissing("no compose tool: neither `docker compose` nor `docker-compose` runs (Debian: apt-get install docker-compose)")


def compose_words(versions: dict[str, str]) -> list[str]:
    """The compose command :func:`check_engine` found, as words."""
    return versions["compose_command"].split()


def check_engine() -> dict[str, str]:
    """The engine's and the compose tool's versions; EngineMissing when either is missing."""
    if not shutil.which("docker"):
        raise EngineMissing("no docker command on this machine")
    info = run("docker", "version", "--format", "{{.Server.Version}}", check=False, timeout=20)
    if info.returncode != 0:
        said = ((info.stderr or info.stdout).strip().splitlines() or ["(no output)"])[-1]
        raise EngineMissing(f"no Docker engine answers ({said})")
    compose = compose_command()
    version = run(*compose, "version", "--short", check=False, timeout=20)
    return {"engine": info.stdout.strip(), "compose": " ".join(compose) + " " + (version.stdout.strip() or "?"),
            "compose_command": " ".join(compose)}


def image_exists(ref: str) -> bool:
    return run("docker", "image", "inspect", ref, check=False, timeout=30).returncode == 0


def image_id(ref: str) -> str:
    return run("docker", "image", "inspect", "--format", "{{.Id}}", ref, timeout=30).stdout.strip()


def image_size_mb(ref: str) -> float:
    return int(run("docker", "image", "inspect", "--format", "{{.Size}}", ref, timeout=30).stdout.strip()) / 1e6


def _sha(*parts: bytes) -> str:
    h = hashlib.sha256()
    for p in parts:
        h.update(hashlib.sha256(p).digest())
    return h.hexdigest()


def base_image(log) -> str:
    """The base image's reference, built here when missing (needs root and debootstrap)."""
    given = os.environ.get("ELDERCARE_DOCKER_BASE")
    if given:
        if not image_exists(given):
            run("docker", "pull", given, timeout=600)
        return given
    ref = f"eldercare-base:{_sha(BASE_SCRIPT.read_bytes())[:12]}"
    if not image_exists(ref):
        if shutil.which("debootstrap") is None:
            raise RuntimeError("tests/docker builds its base image with deploy/base-image.sh, which needs debootstrap "
                               "(apt-get install debootstrap; .ci/run installs it), or set ELDERCARE_DOCKER_BASE=python:3.11-slim "
                               "where that image can be pulled")
        t = time.monotonic()
        run("sh", str(BASE_SCRIPT), ref, timeout=900)
        log(f"built base image {ref} in {time.monotonic() - t:.0f} s")
    return ref


def wheelhouse(log) -> list[str]:
    """Fill deploy/wheels/ for this pyproject.toml (once); the wheel names, sorted."""
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    have = WHEELS_STAMP.read_text().strip() if WHEELS_STAMP.exists() else ""
    if have != want or not any(WHEELS.glob("*.whl")):
        t = time.monotonic()
        run("sh", str(ROOT / "deploy" / "wheels.sh"), sys.executable, timeout=900)
        WHEELS_STAMP.write_text(want + "\n")
        log(f"filled deploy/wheels/ in {time.monotonic() - t:.0f} s")
    return sorted(p.name for p in WHEELS.glob("*.whl"))


def context_hash(base_id: str, wheels: list[str]) -> str:
    files = [ROOT / f for f in CONTEXT] + sorted(p for p in (ROOT / "services").rglob("*")
                                                 if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")
    parts = [base_id.encode(), "\n".join(wheels).encode()]
    for f in files:
        parts += [str(f.relative_to(ROOT)).encode(), f.read_bytes()]
    return _sha(*parts)[:12]


def remove_old_images(keep: str, older_than_s: float = 3 * 3600) -> None:
    """Remove eldercare-test images built hours ago (not one another test run on this machine may be using now)."""
    for ref in run("docker", "image", "ls", "--format", "{{.Repository}}:{{.Tag}}", TEST_REPO, timeout=30).stdout.split():
        if ref == keep:
            continue
        created = run("docker", "image", "inspect", "--format", "{{.Created}}", ref, check=False, timeout=30).stdout.strip()
        try:
            age = time.time() - datetime.fromisoformat(created[:26].rstrip("Z")).replace(tzinfo=timezone.utc).timestamp()
        except ValueError:
            continue
        if age > older_than_s:
            run("docker", "image", "rm", ref, check=False, timeout=60)


@dataclass(frozen=True)
class Image:
    ref: str
    base: str
    size_mb: float
    built_s: float | None  # None: found, not built by this run


def eldercare_image(log) -> Image:
    """The image of this tree, built from deploy/Dockerfile on the base image (once per content)."""
    base = base_image(log)
    wheels = wheelhouse(log)
    ref = f"{TEST_REPO}:{context_hash(image_id(base), wheels)}"
    built = None
    if not image_exists(ref):
        t = time.monotonic()
        run("docker", "build", "--quiet", "-f", "deploy/Dockerfile", "--build-arg", f"BASE={base}", "--build-arg", "PIP_NO_INDEX=1",
            "-t", ref, ".", cwd=ROOT, timeout=900, env={**os.environ, "DOCKER_BUILDKIT": "0"})
        built = time.monotonic() - t
        log(f"built {ref} in {built:.0f} s")
        remove_old_images(keep=ref)
        # the builder stage stays behind untagged (the legacy builder keeps it): not one per run on the disk
        run("docker", "image", "prune", "--force", "--filter", "label=org.eldercare.stage=builder", check=False, timeout=120)
    return Image(ref, base, image_size_mb(ref), built)
