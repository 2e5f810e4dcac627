# Two commands: `make sim` (the main job) and `make test` (the whole suite).
# Both build .venv with the pinned wheels, the csea_msgs interface package and this package.
SHELL := /bin/bash
PYTHON ?= python3
# The ROS 2 distribution of the wheels: kilted (default) or jazzy (`make test DISTRO=jazzy`,
# a venv of its own).  On a machine with ROS 2 installed use colcon instead (README).
DISTRO ?= kilted
ifeq ($(DISTRO),kilted)
VENV := .venv
REQUIREMENTS := requirements.txt
BUILD_REQUIREMENTS := requirements-build.txt
else ifeq ($(DISTRO),jazzy)
VENV := .venv-jazzy
REQUIREMENTS := requirements-jazzy.txt
BUILD_REQUIREMENTS := requirements-build-jazzy.txt
else
$(error DISTRO must be kilted or jazzy, got '$(DISTRO)')
endif
PY := $(VENV)/bin/python
# DDS stays on this machine; a user may override either variable.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 42
export MPLBACKEND ?= Agg
SCENARIO ?= thesis_sim
PYTEST_ARGS ?=

.PHONY: all venv browser sim test lint bench clean
all: test

$(VENV)/.deps: $(REQUIREMENTS) requirements-common.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip==24.3.1 setuptools==75.6.0 wheel==0.45.1
	$(PY) -m pip install --quiet -r $(REQUIREMENTS)
	touch $@

$(VENV)/.msgs: $(VENV)/.deps $(BUILD_REQUIREMENTS) $(shell find msg_defs/csea_msgs -type f 2>/dev/null) scripts/build_interfaces.sh
	bash scripts/build_interfaces.sh $(VENV) $(BUILD_REQUIREMENTS)
	touch $@

$(VENV)/.pkg: $(VENV)/.msgs setup.py setup.cfg package.xml $(shell find csea_ros config -type f -not -name '*.pyc' 2>/dev/null)
	CSEA_ROS_PIP_LAYOUT=1 $(PY) -m pip install --quiet --no-deps --no-build-isolation --force-reinstall .
	rm -rf build/lib build/bdist* *.egg-info
	touch $@

venv: $(VENV)/.pkg

# The scenario through the ROS graph (every node its own process, lockstep on sim time): leaves
# runs/<scenario>-<time>/ with run.mcap, summary.json, plot.png, params and node logs.
RUN_DIR ?= runs/$(notdir $(basename $(SCENARIO)))-$(shell date +%Y%m%d-%H%M%S)
sim: venv
	$(PY) -m csea_ros.cli.run --scenario $(SCENARIO) --out $(RUN_DIR)

# The report test opens csea-analyze's HTML page in a headless Chromium (Debian's package).
SUDO := $(if $(filter 0,$(shell id -u)),,sudo)
browser:
	@command -v chromium >/dev/null 2>&1 || { $(SUDO) apt-get update -qq && \
		DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium; }

test: venv browser
	$(PY) -m pytest $(PYTEST_ARGS)

lint: venv
	$(VENV)/bin/ruff check csea_ros test benchmarks
	$(PY) -m mypy

bench: venv
	$(PY) benchmarks/run_all.py

clean:
	rm -rf .venv .venv-jazzy build runs .pytest_cache
