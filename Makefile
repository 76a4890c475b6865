# eldercare: the two commands a fresh machine needs are `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench bench-full venv clean

# deploy/install.sh is also the install step of the image (deploy/Dockerfile)
$(STAMP): pyproject.toml
	PYTHON=$(PYTHON) sh deploy/install.sh $(VENV) -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

## make demo: the whole system on this machine, simulated cameras, a fall, console notifications
demo: $(STAMP)
	$(VENV)/bin/eldercare demo

## make test: every test (unit, process-level, browser); installs what it needs first
test: $(STAMP)
	$(PY) -m pytest -q

## make bench: every benchmark and its baselines, quick (< 10 min); rewrites docs/BENCHMARKS.md, bench/results/, docs/bench/
bench: $(STAMP)
	$(PY) bench/run.py --quick

## make bench-full: the same at full length (whole scenarios, 60 s dwell, day-in-the-flat; about an hour)
bench-full: $(STAMP)
	$(PY) bench/run.py --full

clean:
	rm -rf $(VENV) .pytest_cache var test-artifacts
