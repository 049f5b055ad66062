# The README's two commands are `make demo` and `make test`; both install what they need.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
BUILD_DIR ?= build/dev
APT_PACKAGES := build-essential libeigen3-dev liboctomap-dev libompl-dev libpcl-dev libgtest-dev
# ROS 1 (Debian's Noetic-era packages, for the system Python 3.11): `igv ros`, its tests and roslaunch.
APT_PACKAGES += python3-rospy python3-roslaunch ros-core python3-sensor-msgs python3-nav-msgs \
  python3-geometry-msgs python3-visualization-msgs python3-std-msgs python3-tf2-ros python3-rosbag \
  python3-message-filters python3-rosgraph-msgs
# Nothing downloads model weights at run time; the MiniLM weights ship in a wheel.
export HF_HUB_OFFLINE := 1
export TRANSFORMERS_OFFLINE := 1
export PYTHONUNBUFFERED := 1

.PHONY: demo test test-loaded install apt venv lint format bench clean

demo: install
	$(VENV)/bin/igv demo --out outputs/demo

CTEST := ctest --test-dir $(BUILD_DIR) --output-on-failure -j2
PYTEST := $(VENV)/bin/pytest -q

test: install
	$(CTEST)
	$(PYTEST)

# `make test` while stress-ng loads the machine (no test may depend on wall-clock speed). The load starts
# before the tests and is stopped after them whatever their result; the exit status is the tests'.
# RUNS=5 repeats the tests under the same load (stopping at the first failure); LOAD sets stress-ng's options.
RUNS ?= 1
LOAD ?= --cpu 2
test-loaded: APT_PACKAGES += stress-ng
test-loaded: install
	@stress-ng $(LOAD) --timeout 6h --quiet & load=$$!; \
	trap 'kill $$load 2>/dev/null; wait $$load 2>/dev/null' EXIT; \
	trap 'exit 130' INT TERM; \
	sleep 1; kill -0 $$load 2>/dev/null || { echo "stress-ng $(LOAD) did not start" >&2; exit 2; }; \
	echo "stress-ng $(LOAD) (pid $$load) is loading the machine"; \
	for run in $$(seq 1 $(RUNS)); do \
	  echo "== loaded test run $$run of $(RUNS)"; \
	  $(CTEST) && $(PYTEST) || exit $$?; \
	done

# Debian packages, installed only when missing (sudo when not root).
apt:
	@missing=""; \
	for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  sudo=""; [ "$$(id -u)" -eq 0 ] || sudo=sudo; \
	  echo "installing apt packages:$$missing"; \
	  $$sudo apt-get update && $$sudo apt-get install -y --no-install-recommends $$missing; \
	fi

# torch is pinned: its CPU build is on this kind of machine's disk; unpinned pulls a CUDA build.
$(VENV)/.build-tools: | apt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q "scikit-build-core>=0.10" "pybind11>=2.12" ninja
	touch $@

venv: $(VENV)/.build-tools

# Editable install with a persistent build dir: C++ rebuilds are incremental and the
# same build also compiles the gtest suite for ctest. flock serialises parallel builds.
install: apt venv
	@mkdir -p $(BUILD_DIR)
	flock $(BUILD_DIR)/.lock $(PY) -m pip install -q --no-build-isolation -e ".[models,test,dev,ray,ros,viz]" \
	  -C build-dir=$(BUILD_DIR) -C cmake.define.BUILD_TESTING=ON

lint: venv
	$(VENV)/bin/ruff check python tests benchmarks
	$(VENV)/bin/ruff format --check python tests benchmarks
	$(VENV)/bin/clang-format --dry-run --Werror $$(git ls-files 'cpp/*.hpp' 'cpp/*.cpp' 'bindings/*.cpp' 'bindings/*.hpp' 'tests/cpp/*.cpp')

format: venv
	$(VENV)/bin/ruff format python tests benchmarks
	$(VENV)/bin/clang-format -i $$(git ls-files 'cpp/*.hpp' 'cpp/*.cpp' 'bindings/*.cpp' 'bindings/*.hpp' 'tests/cpp/*.cpp')

# Every benchmark (or BENCHES="bench_planner bench_sim") writes benchmarks/results/<name>.json; then the
# README's benchmark table is rendered from those files and printed (benchmarks/render_readme.py; a test
# checks that README.md agrees with the committed JSON). Not part of `make test`.
BENCHES ?= $(patsubst benchmarks/%.py,%,$(sort $(wildcard benchmarks/bench_*.py)))
BENCH_RESULTS ?= benchmarks/results
bench: install
	@mkdir -p $(BENCH_RESULTS)
	@for b in $(BENCHES); do \
	  echo "== $$b"; $(PY) benchmarks/$$b.py --json $(BENCH_RESULTS)/$$b.json || exit 1; \
	done
	$(PY) benchmarks/render_readme.py --results $(BENCH_RESULTS) --write

clean:
	rm -rf build outputs
