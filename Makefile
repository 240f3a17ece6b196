# manip — `make run` opens the app on the simulated arm, `make test` runs the suite.
# Both create .venv and install the project into it on first use (idempotent: a stamp
# file records the inputs of the last install, so later calls skip pip entirely).

PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: install run test test-fast test-all lint bench bench-smoke urdf firmware firmware-config clean

install: $(STAMP)

# the library (.) and its applications (apps/: the manip command, the app, the preview)
$(STAMP): pyproject.toml apps/pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]' -e ./apps
	@touch $(STAMP)

# the simulated arm's device is the firmware's C core: built with the machine's gcc
run: install firmware
	$(BIN)/manip app

# Never installs system packages: the tests that need one (Chromium for the 3D view's
# browser test) skip and say why; `scripts/ensure-browser.sh` (run by .ci/run) installs it.
test: install firmware
	$(BIN)/python -m pytest -q -n auto --durations=25

# The C firmware (docs/firmware.md): the host build always (the machine's gcc); the STM32
# builds when arm-none-eabi-gcc is here (`sh scripts/ensure-firmware-tools.sh` installs it
# and QEMU, as root; the tests that need them skip without them and say why).
firmware:
	$(MAKE) --no-print-directory -C firmware

# firmware/generated/ from robot_description/manip3.yaml (the tests check it is in sync)
firmware-config: install
	$(BIN)/manip firmware config

# ruff (lint and format) over the repo, mypy over the modules pyproject.toml lists
lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test-fast: install firmware
	$(BIN)/python -m pytest -q -n auto -m "not slow and not realtime" --durations=15

# The benchmarks run in their own environment, .venv-bench: manip plus the peers they
# are measured against (bench/requirements.txt), which manip itself does not depend on.
BENCH_STAMP := .venv-bench/.installed
$(BENCH_STAMP): pyproject.toml apps/pyproject.toml bench/requirements.txt
	@test -x .venv-bench/bin/python || $(PYTHON) -m venv .venv-bench || python3 -m venv .venv-bench
	.venv-bench/bin/python -m pip install --quiet --upgrade pip
	.venv-bench/bin/python -m pip install --quiet -e . -e ./apps -r bench/requirements.txt
	@touch $(BENCH_STAMP)

bench: $(BENCH_STAMP) firmware
	.venv-bench/bin/python bench/run_all.py

# every benchmark at a size that takes seconds, in the test environment (no peers' installs:
# a benchmark whose peer is missing says so and measures the rest), so that none rots
bench-smoke: install firmware
	$(BIN)/python bench/run_all.py --smoke --jobs 2

urdf: install
	$(BIN)/manip urdf

clean:
	rm -rf $(VENV) .venv-bench build src/*.egg-info .pytest_cache
	$(MAKE) --no-print-directory -C firmware clean
