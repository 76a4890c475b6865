"""A benchmark row knows the code it ran on, and the report marks it stale once that code changed (bench/code_version.py)."""
import datetime as dt
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import code_version, report


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], check=True, capture_output=True, text=True).stdout.strip()


def commit(repo: Path, path: str, text: str, when: str) -> str:
    f = repo / path
    f.parent.mkdir(parents=True, exist_ok=True)
    f.write_text(text)
    git(repo, "add", path)
    env = {"GIT_AUTHOR_DATE": when, "GIT_COMMITTER_DATE": when}
    subprocess.run(["git", "-C", str(repo), "commit", "-q", "-m", f"change {path}"], check=True, capture_output=True,
                   env={**os.environ, **env})
    return git(repo, "rev-parse", "HEAD")


@pytest.fixture
def repo(tmp_path, monkeypatch):
    for k, v in {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@example.invalid", "GIT_COMMITTER_NAME": "t",
                 "GIT_COMMITTER_EMAIL": "t@example.invalid", "GIT_CONFIG_GLOBAL": "/dev/null"}.items():
        monkeypatch.setenv(k, v)
    git(tmp_path, "init", "-q")
    return tmp_path


def test_a_row_is_stale_only_after_a_commit_to_the_code_it_ran_on(repo):
    first = commit(repo, "services/tracker/core.py", "a = 1\n", "2026-12-01T10:00:00Z")
    row = {"scenario": "walk", "date": "2026-12-01 10:05 UTC", "code": code_version.stamp(repo)}
    assert row["code"] == {"commit": first, "modified": False}
    assert code_version.changed_since(row, code_version.changes(repo), repo) == []
    commit(repo, "docs/TRACKER.md", "words\n", "2026-12-02T10:00:00Z")  # not code: still fresh
    assert code_version.changed_since(row, code_version.changes(repo), repo) == []
    second = commit(repo, "services/tracker/core.py", "a = 2\n", "2026-12-03T10:00:00Z")
    changed = code_version.changed_since(row, code_version.changes(repo), repo)
    assert [c.commit for c in changed] == [second[:len(changed[0].commit)]]
    assert changed[0].subject == "change services/tracker/core.py"
    # the row run on the second commit is fresh; one run on modified code says so
    assert code_version.changed_since({"code": code_version.stamp(repo)}, code_version.changes(repo), repo) == []
    (repo / "services" / "tracker" / "core.py").write_text("a = 3\n")
    assert code_version.stamp(repo) == {"commit": second, "modified": True}
    (repo / "tests").mkdir()
    (repo / "services" / "tracker" / "core.py").write_text("a = 2\n")
    (repo / "tests" / "t.py").write_text("x\n")  # a change outside the code is not a modification of it
    assert code_version.stamp(repo)["modified"] is False


def test_a_row_without_a_stamp_is_judged_by_its_date(repo):
    commit(repo, "services/tracker/a.py", "1\n", "2026-12-01T10:00:30Z")
    commit(repo, "services/notify/b.py", "1\n", "2026-12-01T12:00:00Z")  # not code a scene runs
    commit(repo, "bench/baselines/common.py", "2\n", "2026-12-02T10:00:00Z")
    history = code_version.changes(repo)
    # a commit in the row's own minute may be the one it ran on: not counted
    assert len(code_version.changed_since({"date": "2026-12-01 10:00 UTC"}, history, repo)) == 1
    assert code_version.changed_since({"date": "2026-12-02 10:00 UTC"}, history, repo) == []
    assert len(code_version.changed_since({"date": "2026-11-30 09:00 UTC"}, history, repo)) == 2
    assert code_version.changed_since({"date": "yesterday"}, history, repo) is None  # not known, never "fresh"


def test_without_git_nothing_is_claimed(tmp_path, monkeypatch):
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))  # no repository above the folder either
    assert code_version.stamp(tmp_path) == {}
    assert code_version.changes(tmp_path) is None
    assert code_version.changed_since({"date": "2026-12-01 10:00 UTC"}, None, tmp_path) is None
    assert code_version.changed_since({"code": {"commit": "0" * 40}}, [], tmp_path) is None


def test_a_commit_the_repository_does_not_have_is_not_known(repo):
    commit(repo, "services/tracker/core.py", "a = 1\n", "2026-12-01T10:00:00Z")
    assert code_version.changed_since({"code": {"commit": "0" * 40}}, code_version.changes(repo), repo) is None


def test_a_row_of_an_abandoned_branch_is_stale_though_no_commit_came_after_it(repo):
    base = commit(repo, "services/tracker/core.py", "a = 1\n", "2026-12-01T10:00:00Z")
    git(repo, "checkout", "-q", "-b", "experiment")
    tried = commit(repo, "services/tracker/core.py", "a = 2\n", "2026-12-02T10:00:00Z")
    row = {"code": code_version.stamp(repo)}
    git(repo, "checkout", "-q", "-")  # back, the experiment left on its branch
    commit(repo, "docs/notes.md", "x\n", "2026-12-03T10:00:00Z")
    assert git(repo, "merge-base", "--is-ancestor", base, "HEAD") == ""
    changed = code_version.changed_since(row, code_version.changes(repo), repo)
    assert [c.commit for c in changed] == [tried[:len(changed[0].commit)]]  # its code is not here


def test_the_report_marks_stale_and_modified_rows_and_says_when_it_cannot_know():
    when = dt.datetime(2026, 12, 3, 10, 0, tzinfo=dt.UTC)
    change = code_version.Change("abc1234", when, "tracker: a change")
    rows = [{"scenario": "walk", "seed": 0, "date": "2026-12-01 10:00 UTC"},
            {"scenario": "lie-bed", "seed": 2, "date": "2026-12-04 10:00 UTC", "code": {"commit": "f" * 40, "modified": True}},
            {"scenario": "cross-2", "seed": 0, "date": "?"}]
    note = report.stale_note(rows, [[change], [], None])
    assert "² stale: 1 row(s) ran on older code" in note and "abc1234" in note and "walk (2026-12-01 10:00 UTC)" in note
    assert "uncommitted changes" in note and "lie-bed (seed 2)" in note
    assert "Not known whether the code changed since: cross-2" in note
    assert report.stale_note(rows[:1], [[]]) is None  # fresh rows: no note
    assert "not known here" in report.stale_note(rows[:1], [None])


def test_a_scene_run_loads_code_only_from_the_paths_a_row_is_judged_by():
    """If an accuracy row's run came to import a package outside CODE_PATHS, a change there would leave rows unmarked."""
    import subprocess as sp

    probe = ("import sys; sys.path[:0] = ['.', 'tests']\n"
             "import pathlib, tempfile\n"
             "import bench.accuracy as harness\n"
             "harness.TRACES = pathlib.Path(tempfile.mkdtemp())  # its trace goes nowhere near the checkout\n"
             "harness.scenario_run('walk', 'quick', seconds=2.2)\n"
             "import os\n"
             "print('\\n'.join(sorted({os.path.relpath(m.__file__) for m in list(sys.modules.values())\n"
             "                         if getattr(m, '__file__', None) and os.path.abspath(m.__file__).startswith(os.getcwd())})))\n")
    out = sp.run([sys.executable, "-c", probe], cwd=ROOT, capture_output=True, text=True, timeout=300, check=True).stdout.split()
    ours = [f for f in out if f.startswith(("services/", "bench/"))]
    assert any(f.startswith("services/tracker/") for f in ours) and any(f.startswith("services/capture/") for f in ours)
    outside = [f for f in ours if not any(f == p or f.startswith(p + "/") for p in code_version.CODE_PATHS)
               and f not in ("services/__init__.py", "bench/__init__.py", "bench/code_version.py")]
    assert outside == [], outside


def test_the_accuracy_table_marks_a_stale_row_and_only_that_row(monkeypatch):
    when = dt.datetime(2026, 12, 3, 10, 0, tzinfo=dt.UTC)
    change = code_version.Change("abc1234", when, "tracker: a change")
    monkeypatch.setattr(code_version, "changes", lambda root=None: [change])
    monkeypatch.setattr(code_version, "changed_since", lambda row, history, root=None, paths=None: [change] if row["seed"] == 1 else [])
    summary = {"median_error_m": 0.05, "p95_error_m": 0.1, "median_xy_error_m": 0.04, "identity_switches": 0, "tracked_fraction": 1.0,
               "false_track_s": 0.0, "longest_false_track_s": 0.0, "track_z_by_posture": {}}
    rows = [{"scenario": "walk", "seed": s, "mode": "quick", "seconds": 20, "scenario_seconds": 30, "people": 1, "ours": summary,
             "triangulation": summary, "date": "2026-12-01 10:00 UTC"} for s in (0, 1)]
    text = report.s_accuracy({"section": "accuracy", "mode": "quick", "command": "c", "date": "d", "machine": {}, "ok": True, "wall_s": 1,
                              "results": {"rows": rows, "errors": []}})
    assert "| walk | 20 / 30 s |" in text and "| walk (seed 1) ² | 20 / 30 s |" in text
    assert "² stale: 1 row(s) ran on older code" in text and "walk (seed 1) (2026-12-01 10:00 UTC)" in text
