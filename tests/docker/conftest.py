"""tests/docker: the image built and the whole system run by a Docker engine with compose.

Skipped, with the reason, where no engine or no compose tool answers. Each test module runs one
compose project (started by a module fixture, taken down with its volumes at the end) and its
tests are drills on it, in file order. ``ELDERCARE_DOCKER_KEEP=1`` leaves the projects running
for a look afterwards (``docker ps``).
"""
from __future__ import annotations

import os

import pytest

from .engine import EngineMissing, Image, check_engine, eldercare_image

_versions: dict | None = None
_missing: str | None = None


def pytest_configure(config):
    config.addinivalue_line("markers", "docker: runs containers on a Docker engine (tests/docker)")


def pytest_collection_modifyitems(config, items):
    global _versions, _missing
    mine = [i for i in items if "tests/docker/" in str(i.fspath).replace(os.sep, "/")]
    if not mine:
        return
    try:
        _versions = check_engine()
    except EngineMissing as exc:
        _missing = str(exc)
    for item in mine:
        item.add_marker(pytest.mark.docker)
        if _missing:
            item.add_marker(pytest.mark.skip(reason=f"tests/docker need a Docker engine and compose: {_missing}"))


@pytest.fixture(scope="session")
def versions() -> dict:
    assert _versions is not None
    return _versions


@pytest.fixture(scope="session")
def image() -> Image:
    """The eldercare image of this tree (built now unless an image of the same content exists)."""
    return eldercare_image(print)
