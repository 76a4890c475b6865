# eldercare: the two commands a fresh machine needs are `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test bench bench-full venv clean compose-demo compose-demo-down

# deploy/install.sh is also the install step of the image (deploy/Dockerfile)
$(STAMP): pyproject.toml
	PYTHON=$(PYTHON) sh deploy/install.sh $(VENV) -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

## make demo: the whole system on this machine, simulated cameras, a fall, console notifications
demo: $(STAMP)
	$(VENV)/bin/eldercare demo

## make compose-demo: the demo in containers (Docker with compose): the image built from deploy/Dockerfile,
## a simulated flat (4 cameras, a fall every ~2 min), console notifications, dashboard on http://127.0.0.1:8300/.
## Without a registry or PyPI (as on the CI machines): make compose-demo OFFLINE=1 (root and debootstrap: a local
## Debian 12 base, deploy/base-image.sh, and the wheelhouse deploy/wheels/). Stop it with make compose-demo-down.
IMAGE    ?= eldercare:0.1.0
DEMO_DIR ?= var/compose-demo
COMPOSE  ?= $(shell docker compose version >/dev/null 2>&1 && echo docker compose || echo docker-compose)
ifdef OFFLINE
BASE     ?= eldercare-base:bookworm
BUILD_ARGS = --build-arg BASE=$(BASE) --build-arg PIP_NO_INDEX=1
else
BASE     ?= python:3.11-slim
BUILD_ARGS = --build-arg BASE=$(BASE)
endif
compose-demo: $(STAMP)
ifdef OFFLINE
	docker image inspect $(BASE) >/dev/null 2>&1 || sh deploy/base-image.sh $(BASE)
	sh deploy/wheels.sh $(PY)
endif
	docker build -f deploy/Dockerfile $(BUILD_ARGS) -t $(IMAGE) .
	docker image prune --force --filter label=org.eldercare.stage=builder >/dev/null
	$(VENV)/bin/eldercare deploy demo $(DEMO_DIR) --image $(IMAGE)
	cd $(DEMO_DIR) && $(COMPOSE) up -d --no-build && $(COMPOSE) ps
	@echo "follow the alarms and the console notifications: cd $(DEMO_DIR) && $(COMPOSE) logs -f alarm notify"

compose-demo-down:
	cd $(DEMO_DIR) && $(COMPOSE) down -v

## make test: every test (unit, process-level, browser, Docker); installs what it needs first. On every core
## (pytest-xdist): a file's tests in one worker, tests/docker in one (tests/conftest.py); then, alone on the machine,
## the whole-system drills (marker `system`: each runs `eldercare demo` in real time). Plain pytest runs all serially.
test: $(STAMP)
	@$(PY) -m pytest -q -n auto --dist loadgroup -m "not system"; a=$$?; \
	$(PY) -m pytest -q -m system; b=$$?; [ $$a -eq 0 ] && [ $$b -eq 0 ]

## make fuzz: the bus fuzz tests at length (decode and every subscribed handler, 20000 payloads per property; about 20 min),
## then the alarm engine's identity properties (2000 random examples each)
fuzz: $(STAMP)
	ELDERCARE_FUZZ_EXAMPLES=20000 $(PY) -m pytest -q -p no:cacheprovider tests/reliability/test_fuzz.py
	ELDERCARE_PROPERTY_EXAMPLES=2000 $(PY) -m pytest -q -p no:cacheprovider tests/alarm/test_identity.py

## make bench: every benchmark and its baselines, quick (< 10 min); rewrites docs/BENCHMARKS.md, bench/results/, docs/bench/
bench: $(STAMP)
	$(PY) bench/run.py --quick

## make bench-full: the same at full length (whole scenarios, 60 s dwell, day-in-the-flat; about an hour)
bench-full: $(STAMP)
	$(PY) bench/run.py --full

clean:
	rm -rf $(VENV) .pytest_cache var test-artifacts
	find deploy/wheels -name '*.whl' -delete
