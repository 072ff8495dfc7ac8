# gr_drl_ros — set-up and the two front-door commands (see README).
#   make demo   the live demo: simulator, navigator, recogniser, recorder; writes out/demo/
#   make test   the whole test suite (builds the venv and the ROS 2 CLI tools first)
# Both create .venv from requirements.txt on first use and are no-ops for set-up afterwards.

SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
# the shared tools (ros2cli sources): ../shared next to the checkout, or SHARED=... as given
SHARED ?= $(abspath ../shared)
STAMP := $(VENV)/.gr_drl_ros-stamp
CLI_STAMP := $(VENV)/.gr_drl_ros-ros2cli-stamp

# DDS never leaves this host; logs stay out of $HOME.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_LOG_DIR ?= $(abspath out/ros_log)
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: venv ros2cli demo test test-fast bench clean

venv: $(STAMP)
$(STAMP): requirements.txt setup.py setup.cfg package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "venv: installing pinned requirements into $(VENV) (first time: a few minutes)"
	@$(PY) -m pip install -q -r requirements.txt 2>&1 | grep -v '^WARNING: Location' || true
	@$(PY) -m pip install -q --no-deps -e . 2>&1 | grep -v '^WARNING: Location' || true
	@# setup.cfg sends scripts to lib/gr_drl_ros (where `ros2 run` looks under colcon); some
	@# setuptools versions honour that for `pip install -e` too: keep them on the venv's PATH
	@for f in $(VENV)/lib/gr_drl_ros/*; do [ -f "$$f" ] && [ ! -e $(VENV)/bin/$$(basename $$f) ] \
	  && ln -s "$$(realpath $$f)" $(VENV)/bin/; done; true
	@$(PY) -c "import rclpy, torch, pybullet, rosbags, mcap, gr_drl_ros, sim_bridge" 2>/dev/null \
	  || { echo "venv: set-up failed (an import does not work)"; exit 1; }
	@test -x $(VENV)/bin/demo && test -x $(VENV)/bin/sim_node \
	  || { echo "venv: set-up failed (executables missing from $(VENV)/bin)"; exit 1; }
	@touch $(STAMP)

# The upstream ros2cli/launch sources (test-time tools) and colcon, into the same venv.
ros2cli: $(CLI_STAMP)
$(CLI_STAMP): $(STAMP)
	@test -f $(SHARED)/ros2cli/install.sh || { echo "ros2cli: $(SHARED)/ros2cli/install.sh not found (set SHARED=...)"; exit 1; }
	@bash $(SHARED)/ros2cli/install.sh $(VENV) --with-colcon
	@touch $(CLI_STAMP)

demo: venv
	@$(VENV)/bin/demo $(DEMO_ARGS)

test: venv ros2cli
	@mkdir -p $(ROS_LOG_DIR)
	@$(PY) -m pytest -q test $(PYTEST_ARGS)

test-fast: venv
	@$(PY) -m pytest -q test -m "not ros" $(PYTEST_ARGS)

bench: venv
	@$(VENV)/bin/benchmark all

clean:
	rm -rf out build install log .pytest_cache
