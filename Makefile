# gr_drl_ros — set-up and the two front-door commands (see README).
#   make demo   the live demo: simulator, navigator, recogniser, recorder; writes out/demo/
#   make test   the whole test suite (builds the venv and, where it can, the ROS 2 CLI tools first)
# Both create .venv from requirements.txt (and build tf2_msgs into it) on first use and are
# no-ops for set-up afterwards.

SHELL := /bin/bash
PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
# the shared tools (ros2cli sources): ../shared next to the checkout, or SHARED=... as given;
# optional: without them (and without a sourced ROS 2 install) the tests that need `ros2`,
# launch and colcon are skipped, except under CI=true, where they are required
SHARED ?= $(abspath ../shared)
STAMP := $(VENV)/.gr_drl_ros-stamp

# DDS never leaves this host; logs stay out of $HOME.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_LOG_DIR ?= $(abspath out/ros_log)
export PIP_DISABLE_PIP_VERSION_CHECK := 1

.PHONY: venv ros2cli demo test test-fast bench clean

venv: $(STAMP)
$(STAMP): requirements.txt requirements-ros.txt setup.py setup.cfg package.xml tools/build_tf2_msgs.sh \
          $(wildcard tools/tf2_msgs/*/*) tools/tf2_msgs/CMakeLists.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@echo "venv: installing pinned requirements into $(VENV) (first time: a few minutes)"
	@$(PY) -m pip install -q -r requirements.txt 2>&1 | grep -v '^WARNING: Location' || true
	@$(PY) -m pip install -q --no-deps -e . 2>&1 | grep -v '^WARNING: Location' || true
	@# setup.cfg sends scripts to lib/gr_drl_ros (where `ros2 run` looks under colcon); some
	@# setuptools versions honour that for `pip install -e` too: keep them on the venv's PATH
	@for f in $(VENV)/lib/gr_drl_ros/*; do [ -f "$$f" ] && [ ! -e $(VENV)/bin/$$(basename $$f) ] \
	  && ln -s "$$(realpath $$f)" $(VENV)/bin/; done; true
	@bash tools/build_tf2_msgs.sh $(VENV)
	@$(PY) -c "import rclpy, tf2_msgs.msg, torch, pybullet, rosbags, mcap, gr_drl_ros, sim_bridge" 2>/dev/null \
	  || { echo "venv: set-up failed (an import does not work)"; exit 1; }
	@test -x $(VENV)/bin/demo && test -x $(VENV)/bin/sim_node \
	  || { echo "venv: set-up failed (executables missing from $(VENV)/bin)"; exit 1; }
	@touch $(STAMP)

# The ROS 2 command line tools, launch and colcon the tests use: a sourced ROS 2 install's
# (ROS_DISTRO set, `ros2` on PATH), else the upstream sources in $(SHARED)/ros2cli installed
# into the venv, else none (test/ros_helpers.py:find_ros_tools decides the same way).
ros2cli: $(STAMP)
	@if [ -n "$${ROS_DISTRO:-}" ] && command -v ros2 >/dev/null && command -v colcon >/dev/null; then \
	  echo "ros2cli: using the ROS 2 $$ROS_DISTRO install's ros2 ($$(command -v ros2)) and colcon"; \
	elif [ -f $(SHARED)/ros2cli/install.sh ]; then \
	  bash $(SHARED)/ros2cli/install.sh $(VENV) --with-colcon; \
	elif [ "$${CI:-}" = true ]; then \
	  echo "ros2cli: ERROR: CI=true needs the ROS 2 tools: no sourced ROS 2 install and no $(SHARED)/ros2cli/install.sh (set SHARED=...)"; exit 1; \
	else \
	  echo "ros2cli: no ROS 2 command line tools (no sourced ROS 2 install, no $(SHARED)/ros2cli): the tests that need ros2, launch or colcon will be skipped"; \
	fi

# the observed robot of `make demo`: an agent of the evaluation's zoo (planner, dwa, teleop), a
# robot the recogniser was not trained as; DEMO_AGENT= drives with the recogniser's own policy
DEMO_AGENT ?= planner
demo: venv
	@$(VENV)/bin/demo $(if $(DEMO_AGENT),--agent $(DEMO_AGENT)) $(DEMO_ARGS)

test: venv ros2cli
	@mkdir -p $(ROS_LOG_DIR)
	@$(PY) -m pytest -q -rs test $(PYTEST_ARGS)

test-fast: venv
	@$(PY) -m pytest -q -rs test -m "not ros" $(PYTEST_ARGS)

bench: venv
	@$(VENV)/bin/benchmark all

clean:
	rm -rf out build install log .pytest_cache
