"""Which version of the code a benchmark row was run on, and whether that code has changed since.

A row's numbers hold for the code that produced them. ``make bench`` in quick mode keeps the rows
of the long scenarios from the last full run, and a run of a few scenarios keeps every other row:
without a check, a row can show the numbers of code that is long gone. Each row is stamped with
the commit it ran on (and whether the code was modified from it); the report marks a row as
*stale* when a commit since then changed the code that decides its numbers (``CODE_PATHS``).
Rows from before the stamp are judged by their date against the dates of those commits.

Git is asked, in the repository the benchmarks run from; where it cannot answer (no git, a copy
without history, a commit that is not there) the answer is ``None``: not known, never "fresh".
"""
from __future__ import annotations

import datetime as _dt
import subprocess
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# what decides an accuracy row's numbers: the packages a scene run loads (the simulator, capture, the tracker,
# the alarm engine, replay's pipeline and scoring, the shared config and schema), the scene harness of the
# baselines and the accuracy harness (each scenario's dwell, capture parameters and length); not the docs, the
# tests, calibration, notify, the dashboard or the runner's other sections (tests/bench/test_code_version.py
# checks that an accuracy row's run loads nothing from elsewhere)
SCENE_PATHS = ("services/sim", "services/capture", "services/tracker", "services/alarm", "services/replay", "services/common",
               "bench/baselines")
CODE_PATHS = SCENE_PATHS + ("bench/accuracy.py",)
# the sections of bench/run.py that are judged too (scene runs of their own), and what decides theirs
SECTION_PATHS = {
    "accuracy": CODE_PATHS,
    "crossing": SCENE_PATHS + ("bench/bench_crossing.py", "bench/variants.py", "services/calibrate"),
    "setups": SCENE_PATHS + ("bench/bench_setups.py", "bench/variants.py"),
    "restarts": SCENE_PATHS + ("bench/bench_setups.py", "bench/variants.py", "bench/accuracy.py"),
}


@dataclass(frozen=True)
class Change:
    commit: str  # short hash
    date: _dt.datetime
    subject: str


def _git(root: Path, *args: str) -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout if out.returncode == 0 else None


def stamp(root: Path = ROOT, paths: tuple[str, ...] = CODE_PATHS) -> dict:
    """``{"commit": full hash, "modified": whether ``paths`` differ from it}`` of the checkout at ``root``, or {}."""
    head = _git(root, "rev-parse", "HEAD")
    status = _git(root, "status", "--porcelain", "--", *paths)
    if head is None or status is None:
        return {}
    return {"commit": head.strip(), "modified": bool(status.strip())}


def parse_date(text: str) -> _dt.datetime | None:
    """A row's date (``YYYY-MM-DD HH:MM UTC``, as bench/run.py writes it) or None."""
    try:
        return _dt.datetime.strptime(text, "%Y-%m-%d %H:%M UTC").replace(tzinfo=_dt.UTC)
    except (TypeError, ValueError):
        return None


def _log(root: Path, *revs: str, paths: tuple[str, ...] = CODE_PATHS) -> list[Change] | None:
    """The commits of ``revs`` (git log's revision arguments) that changed ``paths``, newest first (None: git cannot say)."""
    out = _git(root, "log", "--format=%h%x09%cI%x09%s", *revs, "--", *paths)
    if out is None:
        return None
    found = []
    for line in out.splitlines():
        h, d, s = (line.split("\t", 2) + ["", ""])[:3]
        try:
            found.append(Change(h, _dt.datetime.fromisoformat(d), s))
        except ValueError:
            continue
    return found


def changes(root: Path = ROOT) -> list[Change] | None:
    """Every commit of the checkout's history that changed CODE_PATHS, newest first (None: git cannot say)."""
    return _log(root)


def changed_since(row: dict, history: list[Change] | None, root: Path = ROOT, paths: tuple[str, ...] = CODE_PATHS) -> list[Change] | None:
    """The commits by which the code differs from what ``row`` ran on: [] when none, None when not known.

    A stamped row: the commits touching CODE_PATHS on either side between its commit and HEAD (those
    since it, and, for a row run on a commit HEAD does not contain, an abandoned branch or a reset,
    those of its own side: that code is not here). A row run on modified code is judged from its
    commit (what was modified is not known: the report says so). An unstamped one: the commits of
    ``history`` (of ``paths``) dated after the minute of its date (a commit in that same minute may
    be the one it ran on, and is not counted). ``paths``: the code that decides it (default: an
    accuracy row's)."""
    code = row.get("code") or {}
    if code.get("commit"):
        return _log(root, f"{code['commit']}...HEAD", paths=paths)
    if history is None:
        return None
    when = parse_date(row.get("date", ""))
    if when is None:
        return None
    return [c for c in history if c.date >= when + _dt.timedelta(minutes=1)]
