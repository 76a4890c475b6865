"""`eldercare eval` on files of another format: one clear line naming the file, the line and the format; exit 2."""
import json
import subprocess
import sys

import pytest

from services.replay.run import FormatError, evaluate_run


def write(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))


@pytest.fixture
def run_dir(tmp_path):
    write(tmp_path / "tracks.jsonl", [{"t": 0.0, "tracks": [{"id": 1, "x": 1.0, "y": 1.0, "z": 1.0}]}])
    return tmp_path


@pytest.mark.parametrize("rows, says", [
    ([{"t": 0.0, "persons": []}], "line 1: no numeric 't' and list 'people'"),  # another tool's truth
    ([{"t": 0.0, "people": [{"id": "anna", "torso": [1.0, 2.0]}]}], "line 1: a 'torso' that is not [x, y, z]"),
    ([{"t": 0.0, "people": [{"id": "anna", "torso": [1, 1, 1]}]}, {"t": 0.1, "people": [{"name": "anna"}]}],
     "line 2: an entry of 'people' without 'id', 'torso'"),
])
def test_a_truth_file_of_another_format_is_refused_naming_the_file_line_and_format(run_dir, tmp_path, rows, says):
    truth = tmp_path / "truth.jsonl"
    write(truth, rows)
    with pytest.raises(FormatError) as err:
        evaluate_run(run_dir, truth)
    assert str(truth) in str(err.value) and says in str(err.value) and "docs/FORMATS.md" in str(err.value)


def test_the_command_prints_one_line_and_exits_2(run_dir, tmp_path):
    truth = tmp_path / "truth.jsonl"
    truth.write_text('{"t": 0.0, "people": [{"id": "anna", "torso": [1, 1, 1]}]}\nnot json\n')
    p = subprocess.run([sys.executable, "-m", "services.cli", "eval", str(run_dir), "--truth", str(truth)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    assert p.stderr.strip().splitlines() == [f"eldercare eval: {truth} line 2: not JSON (Expecting value)"]


def test_a_well_formed_pair_is_still_scored(run_dir, tmp_path):
    truth = tmp_path / "truth.jsonl"
    write(truth, [{"t": 0.0, "people": [{"id": "anna", "torso": [1.0, 1.0, 1.0], "posture": "standing"}]}])
    assert "median_error_m" in evaluate_run(run_dir, truth)
