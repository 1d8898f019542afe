# MacroNav developer entry points. `make demo` installs everything and runs the main job;
# `make test` runs every test suite (ctest, the onboard consumer build, pytest).
PYTHON  ?= python3
JOBS    ?= 2
BUILD   ?= build/cpp
PREFIX  ?= $(CURDIR)/build/install
SAN_BUILD ?= build/sanitize
PIP_EXTRAS ?= test,ray,deploy,ros
CMAKE_LAUNCHER := $(if $(shell command -v ccache 2>/dev/null),-DCMAKE_CXX_COMPILER_LAUNCHER=ccache,)

APT_PACKAGES = build-essential cmake git libeigen3-dev liboctomap-dev libopencv-dev libgtest-dev \
               libbenchmark-dev libnanoflann-dev

.PHONY: all deps install demo test cpp-test onboard pytest bench sanitize clean

all: install

# Debian packages, only when one is missing (apt needs root, which CI and the dev machines have).
deps:
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "Installing Debian packages:$$missing"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing; \
	fi

# The Python package, built by scikit-build-core (incremental: build/{wheel_tag} is kept).
install: deps
	$(PYTHON) -m pip install --quiet ".[$(PIP_EXTRAS)]"

demo: install
	macronav demo

$(BUILD)/CMakeCache.txt:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release -DCMAKE_INSTALL_PREFIX=$(PREFIX) $(CMAKE_LAUNCHER)

cpp-test: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j $(JOBS)
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# Install the C++ package and build the separate onboard example against it.
onboard: cpp-test
	cmake --install $(BUILD) --component cpp
	cmake -S cpp/examples/onboard -B build/onboard -DCMAKE_PREFIX_PATH=$(PREFIX) $(CMAKE_LAUNCHER)
	cmake --build build/onboard -j $(JOBS)
	./build/onboard/onboard_example

pytest: install
	$(PYTHON) -m pytest -q tests/python

test: cpp-test onboard pytest

bench: deps $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j $(JOBS) --target macronav_bench
	./$(BUILD)/cpp/bench/macronav_bench --benchmark_min_time=0.2
	$(PYTHON) -m pip install --quiet ".[bench]"
	$(PYTHON) -m macronav.bench core

sanitize: deps
	cmake -S . -B $(SAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMACRONAV_SANITIZE=ON -DMACRONAV_BUILD_BENCH=OFF $(CMAKE_LAUNCHER)
	cmake --build $(SAN_BUILD) -j $(JOBS) --target macronav_tests
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ctest --test-dir $(SAN_BUILD) --output-on-failure -j $(JOBS)

clean:
	rm -rf build
