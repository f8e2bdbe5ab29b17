# Developer entry points. Everything installs from this repository's own files:
# `make setup` builds .venv with ROS 2 Kilted from PyPI wheels plus the test tools, every
# package at the exact version of requirements/lock.txt (`make lock` refreshes it).

VENV    := .venv
BIN     := $(CURDIR)/$(VENV)/bin
PYTHON  ?= $(or $(shell command -v python3.11 2>/dev/null),python3)
STAMP   := $(VENV)/.setup.stamp
LOCK    := requirements/lock.txt
PYTEST_ARGS ?=

# Console scripts (cberb, gyro_sim, ...) must be found by subprocess tests.
# Each run gets a fresh ROS domain (1..100, from the shell's PID) so parallel runs and
# stray nodes do not cross-talk; discovery stays on this host.
RUN_ENV = PATH="$(BIN):$$PATH" \
	RMW_IMPLEMENTATION=rmw_fastrtps_cpp \
	ROS_AUTOMATIC_DISCOVERY_RANGE=$${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST} \
	ROS_DOMAIN_ID=$$(( $$$$ % 100 + 1 ))

export PIP_DISABLE_PIP_VERSION_CHECK := 1
export MPLBACKEND := Agg

.PHONY: setup lock lint test test-live test-offline test-exclusive test-kernels kernel-Prescott kernel-Sandybridge kernel-simd demo soak bench figures docs clean distclean

setup: $(STAMP)

# Re-runs only when the package metadata or the lock changes; a second `make setup` is a
# no-op. The lock is a constraints file; the check after the install fails on any package
# that is installed at a version the lock does not name (a dependency the lock lacks).
$(STAMP): setup.py package.xml $(LOCK)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --progress-bar off -c $(LOCK) pip
	$(BIN)/python -m pip install --progress-bar off -c $(LOCK) -e '.[ros,test]'
	$(BIN)/python tools/lock.py $(LOCK)
	touch $@

# Rebuild the lock: a scratch venv, the newest versions the registry serves, frozen.
lock:
	rm -rf .lock-venv
	$(PYTHON) -m venv .lock-venv
	.lock-venv/bin/python -m pip install --progress-bar off --upgrade pip
	.lock-venv/bin/python -m pip install --progress-bar off -e '.[ros,test]'
	.lock-venv/bin/python tools/lock.py --write $(LOCK)
	rm -rf .lock-venv

lint: setup
	$(BIN)/ruff check .
	$(BIN)/mypy cberb_ros

# Two lanes at once on the two cores, each printed whole when it ends (-O): the live tests
# (real nodes, DDS discovery, timing; marker `ros`) at normal priority, then the kernel
# runs; the offline tests at nice 10, so that they never delay a live test's timing.
# The lanes use different ROS domains. Last, alone, the few tests whose measure is timing
# itself (marker `exclusive`: lost samples, gaps at 1 kHz).
test: setup lint
	@$(MAKE) --no-print-directory -j2 -O test-live test-offline
	@$(MAKE) --no-print-directory test-exclusive

test-live: setup
	@$(RUN_ENV) sh -c 'echo "== live tests, ROS_DOMAIN_ID=$$ROS_DOMAIN_ID"; \
		exec "$(BIN)/pytest" -m "ros and not slow and not exclusive" $(PYTEST_ARGS)'
	@nice -n 10 $(MAKE) --no-print-directory test-kernels

test-offline: setup
	@echo "== offline tests"
	@$(RUN_ENV) ROS_DOMAIN_ID=$$(( $$$$ % 100 + 101 )) nice -n 10 \
		$(BIN)/pytest -m "not ros and not slow and not exclusive" $(PYTEST_ARGS)

test-exclusive: setup
	@$(RUN_ENV) sh -c 'echo "== timing-critical tests alone, ROS_DOMAIN_ID=$$ROS_DOMAIN_ID"; \
		exec "$(BIN)/pytest" -m "exclusive and not slow" $(PYTEST_ARGS)'

# The numerical tests again under other OpenBLAS kernels and without numpy's highest SIMD
# level: a result that hangs on the last bit of one kernel fails here (docs/testing.md).
# The three runs go at once (-j3 on 2 cores: CPU-bound, so no slower than in turn), each
# with its output kept together (-O).
CLI_KERNEL_TESTS := $(addprefix test/cli/test_cli_physics.py::test_,match_gives_zero_split \
	match_round_trips_through_the_printed_digits an_unmatchable_bias_names_its_margin_in_hz_and_v \
	frequencies_then_invert_round_trip_through_the_cli)
# The time-domain model (test_model_transient*) runs in numba's compiled loop, which neither
# OpenBLAS nor numpy's dispatch reaches; it is left out of these runs.
KERNEL_TESTS ?= -m "not slow and not ros" test/model test/sensor $(CLI_KERNEL_TESTS) \
	test/bags/test_sample_bags.py test/bags/test_legacy_bags.py \
	--ignore-glob='test/model/test_model_transient*'
KERNEL_PYTEST = $(RUN_ENV) $(BIN)/pytest -q -p no:cacheprovider $(KERNEL_TESTS)

test-kernels: setup
	@$(MAKE) --no-print-directory -j3 -O kernel-Prescott kernel-Sandybridge kernel-simd

kernel-Prescott kernel-Sandybridge:
	@echo "== OPENBLAS_CORETYPE=$(patsubst kernel-%,%,$@)"
	@OPENBLAS_CORETYPE=$(patsubst kernel-%,%,$@) $(KERNEL_PYTEST)

kernel-simd:
	@echo "== NPY_DISABLE_CPU_FEATURES=$$($(BIN)/python tools/simd_level.py)"
	@NPY_DISABLE_CPU_FEATURES="$$($(BIN)/python tools/simd_level.py)" $(KERNEL_PYTEST)

demo: setup
	$(RUN_ENV) $(BIN)/cberb demo

soak: setup
	$(RUN_ENV) $(BIN)/pytest -m slow $(PYTEST_ARGS)

bench: setup
	@set -e; for script in bench/*.py; do \
		[ -e "$$script" ] || continue; \
		echo "== $$script"; \
		$(RUN_ENV) $(BIN)/python "$$script"; \
	done

figures: setup
	$(RUN_ENV) $(BIN)/cberb figures --out docs/figures

clean:
	rm -rf build install log .lock-venv .pytest_cache .mypy_cache .ruff_cache .hypothesis *.egg-info
	find . -path ./$(VENV) -prune -o -name __pycache__ -type d -exec rm -rf {} +

distclean: clean
	rm -rf $(VENV)

# Rewrite the tables in README.md and docs/nodes.md that restate code (test/test_docs.py checks).
docs: setup
	$(BIN)/python -m cberb_ros.docgen
