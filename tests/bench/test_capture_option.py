"""bench/bench_capture_option.py: a capture option beside the defaults on the quick windows."""
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import bench_capture_option  # noqa: E402


def test_a_capture_option_is_scored_beside_the_defaults(capsys, tmp_path):
    out = tmp_path / "capture_option.json"
    assert bench_capture_option.main(['{"diff_threshold": 255}', "walk", "--seconds", "6", "--workers", "1", "--out", str(out)]) == 0
    rec = json.loads(out.read_text())  # for docs/BENCHMARKS.md
    assert rec["results"]["capture"] == {"diff_threshold": 255} and rec["results"]["rows"][0]["scenario"] == "walk"
    assert "bench_capture_option.py" in rec["command"] and rec["machine"]["cores"] >= 1
    row = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("| walk |"))
    defaults, blind = [c.strip() for c in row.strip("|").split("|")[1:]]
    median, p95, switches, tracked, _ = [v.strip() for v in defaults.split("/")]
    assert float(median) < 10 and float(tracked.rstrip(" %")) >= 75  # the defaults follow the walker (found within 1 s)
    assert blind.startswith("– / –") or blind.split("/")[3].strip() == "0 %"  # no pixel differs by 255: nobody seen


def test_bad_capture_parameters_are_named(capsys):
    with pytest.raises(SystemExit):
        bench_capture_option.main(["not json", "walk"])
    assert "capture must be a JSON object" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        bench_capture_option.main(["{}", "walk", "--seconds", "1"])
    assert "--seconds must be over 2" in capsys.readouterr().err
