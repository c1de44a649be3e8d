# Commands of the project (CONTRACT.md section 4). `make demo` and `make test` run
# `make setup` first; setup builds .venv/ at the repository root and does nothing else.

SHELL := /bin/bash
.DEFAULT_GOAL := help

PYTHON ?= python3
VENV   := .venv
VPY    := $(VENV)/bin/python
VPIP   := $(VPY) -m pip
PKGS   := palm_planner palm_sim palm_driver

# The stamp's name is a hash of everything that decides what setup installs (and of
# the Python version), so `make setup` reinstalls exactly when one of them changed.
# After editing the setup recipe itself, run `make clean setup`.
PY_VERSION   := $(shell $(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])')
SETUP_INPUTS := requirements.txt requirements-ros.txt $(foreach p,$(PKGS),src/$(p)/setup.py src/$(p)/setup.cfg)
SETUP_HASH   := $(shell { echo $(PY_VERSION); cat $(SETUP_INPUTS); } | sha256sum | cut -c1-16)
STAMP        := $(VENV)/.stamp-$(SETUP_HASH)

# palm_interfaces (msg/srv/action) is built into $(VENV) by tools/build_interfaces.py when a
# file under src/palm_interfaces or the script changes (the stamp's name hashes their names and
# contents), and after the Python packages were (re)installed ($(STAMP) is then newer): a pip
# reinstall of the ROS wheels undoes the include-path fix that the build makes.
IFACE_HASH  := $(shell { find src/palm_interfaces -type f -print0 | sort -z | xargs -0 sha256sum; \
                         sha256sum tools/build_interfaces.py; } | sha256sum | cut -c1-16)
IFACE_STAMP := $(VENV)/.interfaces-$(IFACE_HASH)

.PHONY: help setup test demo bench property-long clean

help:
	@echo "make demo    the ROS 2 suite in simulation: plan the pentagon over the service, execute it from 3 drops (runs setup first)"
	@echo "make test    run the whole test suite (runs setup first)"
	@echo "make setup   create or update $(VENV)/ (Python packages, ROS 2, palm_interfaces, console scripts)"
	@echo "make bench   run the planner benchmark"
	@echo "make property-long  the model's property tests with PROPERTY_SCALE (default 10) times their examples"
	@echo "make clean   remove $(VENV)/"

setup: $(STAMP) $(IFACE_STAMP)

# Editable installs go through PEP 660 (--use-pep517): pip then writes the console
# scripts into $(VENV)/bin. The legacy `setup.py develop` path would honour the ament
# setup.cfg ([develop] script_dir=$$base/lib/<pkg>) and hide them in $(VENV)/lib/<pkg>/.
# flock on the Makefile keeps two concurrent `make` runs from installing at once.
$(STAMP):
	@set -euo pipefail; exec 9<Makefile; flock 9; \
	if [ -e $@ ]; then exit 0; fi; \
	have="$$($(VPY) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || true)"; \
	if [ "$$have" != "$(PY_VERSION)" ]; then \
	  echo "setup: creating $(VENV)/ with $(PYTHON) $(PY_VERSION)"; \
	  rm -rf $(VENV); $(PYTHON) -m venv $(VENV); \
	else \
	  echo "setup: updating $(VENV)/"; \
	fi; \
	rm -f $(VENV)/.stamp-*; \
	$(VPIP) install -q -r requirements.txt -r requirements-ros.txt; \
	$(VPIP) install -q --no-deps --no-build-isolation --use-pep517 \
	  $(foreach p,$(PKGS),-e src/$(p)); \
	for s in palm-plan palm-sim palm-planner-node palm-client palm-sim-node palm-driver palm-bringup palm-demo; do \
	  if [ ! -x $(VENV)/bin/$$s ]; then echo "setup: $(VENV)/bin/$$s was not installed" >&2; exit 1; fi; \
	done; \
	touch $@; \
	echo "setup: Python packages and console scripts in $(VENV)/ are installed"

$(IFACE_STAMP): $(STAMP)
	@set -euo pipefail; exec 9<Makefile; flock 9; \
	if [ -e $@ ] && [ $@ -nt $(STAMP) ]; then exit 0; fi; \
	echo "setup: building palm_interfaces into $(VENV)/ (about 40 s of CPU)"; \
	rm -f $(VENV)/.interfaces-*; \
	$(VPY) tools/build_interfaces.py; \
	touch $@

# pytest exits 5 when it collected no tests: that is a failure here, CI must run tests.
test: setup
	@rc=0; $(VPY) -m pytest $(PYTEST_ARGS) || rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests, which counts as a failure" >&2; fi; \
	exit $$rc

# The demo runs the ROS 2 suite end to end (palm-demo, src/palm_driver/palm_driver/demo.py):
# palm-bringup in simulation, a frictionless homing plan for the pentagon over the planner's
# service, executed through the driver's action from three random drops; exit 0 only when
# every run ends in the goal. Node output: /tmp/palm-demo-bringup.log.
demo: setup
	$(VENV)/bin/palm-demo

bench: setup
	$(VPY) bench/plan_bench.py

# The model's property tests (hypothesis) with PROPERTY_SCALE times their examples, derandomized
# as in CI unless HYPOTHESIS_PROFILE=explore: longer runs found flaws of the friction model that
# the CI's examples did not (src/palm_planner/test/part_strategies.py).
PROPERTY_TESTS := $(addprefix src/palm_planner/test/,test_geometry.py test_mechanics.py test_friction.py \
                    test_tracking.py test_opening_changes.py test_tiltmaps.py test_frictionless_search.py)
property-long: setup
	PROPERTY_SCALE=$(or $(PROPERTY_SCALE),10) $(VPY) -m pytest -p no:cacheprovider $(PROPERTY_TESTS)

clean:
	rm -rf $(VENV)
