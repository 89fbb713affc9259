# lightest — set-up, demo, tests, benchmarks. Every target installs what it needs.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
SYSTEM_LIBS := libusb-1.0-0 libgomp1 libegl1 libegl-mesa0 libgl1-mesa-dri libgles2
# Headless Chromium and its driver: the lightest web page's tests and make demo's picture of it.
SYSTEM_LIBS += chromium chromium-driver
DEMO_OUT ?= out/demo

.PHONY: setup system venv demo test bench lint format certs clean

# pyrealsense2 2.54 (the last SDK writing ROS1 .bag) cannot share a venv with 2.59: its own
# venv, used by the tests that check our .bag writer against librealsense's playback.
RS254_VENV := .venv-rs254
RS254_STAMP := $(RS254_VENV)/.installed

setup: system $(STAMP) $(RS254_STAMP)

# System libraries Open3D (libusb, libgomp) and headless EGL rendering (Mesa llvmpipe) need.
system:
	@missing=""; for pkg in $(SYSTEM_LIBS); do \
	  dpkg-query -W -f='$${Status}' $$pkg 2>/dev/null | grep -q "ok installed" || missing="$$missing $$pkg"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "installing system libraries:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,rerun]'
	@touch $(STAMP)

# three.js for the lightest web page, pinned and checked (tools/fetch_three.py): the page
# needs no network.
THREE := lightest/web/static/three/VERSION
setup: $(THREE)
$(THREE): tools/fetch_three.py | $(STAMP)
	$(PY) tools/fetch_three.py

$(RS254_STAMP):
	@test -x $(RS254_VENV)/bin/python || $(PYTHON) -m venv $(RS254_VENV)
	$(RS254_VENV)/bin/python -m pip install -q pyrealsense2==2.54.2.5684 numpy
	@touch $(RS254_STAMP)

demo: setup
	$(VENV)/bin/lightest info recordings/default
	$(VENV)/bin/lightest ratio recordings/default --out $(DEMO_OUT)/ratio --frames 6:32
	$(VENV)/bin/lightest estimate recordings/default --out $(DEMO_OUT)/lights.jsonl --viz $(DEMO_OUT)/viz --rerun $(DEMO_OUT)/lights.rrd
	$(VENV)/bin/lightest render recordings/default --objects recordings/default/scene.json --out $(DEMO_OUT)/composite
	$(VENV)/bin/lightest -v serve recordings/default --stream demo --listen tcp/127.0.0.1:0
	$(PY) -m lightest.web.snapshot recordings/default --frame 11 --objects recordings/default/scene.json --out $(DEMO_OUT)/web_00011.png
	@echo "demo: ratio maps in $(DEMO_OUT)/ratio, lights in $(DEMO_OUT)/lights.jsonl, pictures in $(DEMO_OUT)/viz, virtual objects in $(DEMO_OUT)/composite, the browser page in $(DEMO_OUT)/web_00011.png, the run for rerun in $(DEMO_OUT)/lights.rrd"

test: setup
	$(PY) -m pytest -q

# Hostile inputs at length (python -m lightest.fuzz; `make test` runs 100 of seed 24): damaged
# recordings of every format, bad argument values and output paths through every command, a
# table of tried/behaved/defects per command and each defect's reproducer (seed, variant).
FUZZ_VARIANTS ?= 3000
FUZZ_SEED ?= 1
FUZZ_JOBS ?= 2

.PHONY: fuzz
fuzz: setup
	$(PY) -m lightest.fuzz --variants $(FUZZ_VARIANTS) --seed $(FUZZ_SEED) --jobs $(FUZZ_JOBS)

bench: setup
	$(VENV)/bin/lightest bench

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m mypy lightest app

format: setup
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# The secure profile's local CA, certificates and configs (README "Secure profile"), once:
# lightest certs never overwrites them. The target is the newest identity's certificate, so
# a folder made before the compositor had its own is refused by name rather than kept.
CERTS ?= certs
certs: $(CERTS)/compositor.pem

$(CERTS)/compositor.pem: | $(STAMP)
	$(PY) -m lightest certs $(CERTS)

clean:
	rm -rf $(VENV) $(RS254_VENV) out .pytest_cache
