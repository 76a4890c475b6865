"""Benchmarks (run as scripts: ``.venv/bin/python bench/bench_*.py``) and the baselines they compare with."""
