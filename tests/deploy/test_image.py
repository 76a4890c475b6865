"""deploy/Dockerfile: one slim image, installed by the same script as `make venv` and CI.

These tests read the Dockerfile, the Makefile and .ci/run and hold them to what docs/DEPLOY.md
promises; tests/docker builds the image and runs it on a Docker engine.
"""
from __future__ import annotations

import fnmatch
import json
import re
import shlex
import subprocess
import tomllib
from pathlib import Path

import yaml

from .spec import CHECKED_IN, ROOT

DOCKERFILE = ROOT / "deploy" / "Dockerfile"
INSTALL = "deploy/install.sh"


def instructions(path: Path = DOCKERFILE) -> list[list[tuple[str, str]]]:
    """The Dockerfile's stages, each a list of (INSTRUCTION, arguments), continuation lines joined;
    the ARGs before the first FROM are stage 0 of :func:`preamble`, not here."""
    return _parse(path)[1:]


def preamble(path: Path = DOCKERFILE) -> list[tuple[str, str]]:
    return _parse(path)[0]


def _parse(path: Path) -> list[list[tuple[str, str]]]:
    text = re.sub(r"\\\n", " ", path.read_text())
    stages: list[list[tuple[str, str]]] = [[]]
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        op, _, rest = line.partition(" ")
        if op.upper() == "FROM":
            stages.append([])
        stages[-1].append((op.upper(), " ".join(rest.split())))
    return stages


def runs(stage) -> list[str]:
    return [args for op, args in stage if op == "RUN"]


def test_image_has_a_builder_stage_and_a_slim_python_311_final_stage():
    stages = instructions()
    assert [s[0][1] for s in stages] == ["${BASE} AS builder", "${BASE}"]
    # what users get; here tests/docker passes a local Debian 12 (deploy/base-image.sh) instead
    assert preamble() == [("ARG", "BASE=python:3.11-slim")]


def test_final_stage_runs_eldercare_as_an_unprivileged_user_without_a_healthcheck():
    final = instructions()[-1]
    users = [args for op, args in final if op == "USER"]
    assert users and users[-1] not in ("root", "0")
    assert [json.loads(args) for op, args in final if op == "ENTRYPOINT"] == [["eldercare"]]
    assert not any(op == "HEALTHCHECK" for stage in instructions() for op, _ in stage)
    # the compose file's volumes and devices rely on these
    assert any("install -d -o eldercare -g eldercare /data" in r for r in runs(final))
    assert any("--groups video" in r for r in runs(final))


def test_final_stage_has_no_build_tools_and_installs_nothing():
    stages = instructions()
    final = stages[-1]
    for r in runs(final):
        assert not re.search(r"\b(apt-get|apt|pip|gcc|make|install\.sh)\b", r), r
    copies = [args for op, args in final if op == "COPY"]
    assert copies == ["--from=builder /opt/eldercare /opt/eldercare"]
    # pip and setuptools leave with the builder: the environment holds only what runs
    assert any("pip uninstall" in r and "setuptools" in r for r in runs(stages[0]))


def _install_calls(text: str) -> list[list[str]]:
    calls = []
    for line in text.splitlines():
        if INSTALL in line:
            words = shlex.split(line.split("&&")[0])
            calls.append(words[words.index(INSTALL):])
    return calls


def test_image_and_ci_install_eldercare_with_the_same_script():
    builder = instructions()[0]
    assert _install_calls("\n".join(runs(builder))) == [[INSTALL, "/opt/eldercare", "."]]
    # make prints the recipe it would run; CI runs `make test`, which needs that recipe first
    dry = subprocess.run(["make", "-n", "-W", "pyproject.toml", ".venv/.installed"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert dry.returncode == 0, dry.stderr
    assert _install_calls(dry.stdout) == [[INSTALL, ".venv", "-e", ".[test]"]]
    ci = (ROOT / ".ci" / "run").read_text()
    assert re.search(r"^make test$", ci, re.M)
    assert not re.search(r"pip install", ci)
    # the image only differs by installing the package itself instead of an editable one with the test extras
    assert subprocess.run(["sh", "-n", str(ROOT / INSTALL)], timeout=10).returncode == 0


def test_image_copies_everything_the_install_needs_and_dockerignore_lets_it_through():
    builder = instructions()[0]
    copied = [args.split()[:-1] for op, args in builder if op == "COPY"]
    sources = {s for group in copied for s in group}
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert sources == {"pyproject.toml", project["readme"], *project["license-files"], "services", INSTALL, "deploy/wheels"}
    allowed = [line[1:].rstrip("/") for line in (ROOT / ".dockerignore").read_text().splitlines() if line.startswith("!")]
    assert sorted(allowed) == sorted(sources)
    assert "**" in (ROOT / ".dockerignore").read_text().splitlines()  # secrets, databases, .venv stay out


def test_every_data_file_of_the_services_is_package_data_of_the_image():
    patterns = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["*"]
    missing = [str(p.relative_to(ROOT)) for p in (ROOT / "services").rglob("*")
               if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".py"
               and not any(fnmatch.fnmatch(p.name, pat) for pat in patterns)]
    assert missing == [], f"not installed by a non-editable install (the image): {missing}"


def test_compose_services_run_the_image_entrypoint_and_build_it_from_the_dockerfile():
    doc = yaml.safe_load(CHECKED_IN.read_text())
    for name, svc in doc["services"].items():
        assert svc["build"] == {"context": ".", "dockerfile": "deploy/Dockerfile"}
        assert "entrypoint" not in svc  # the command is the argument list of `eldercare`
    exposed = next(args for op, args in instructions()[-1] if op == "EXPOSE").split()
    assert set(exposed) == {"7447", "8100", "8200", "8300", "8400"}  # the router's and the base port of each service
