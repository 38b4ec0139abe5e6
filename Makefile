# Two commands for a fresh machine: `make demo` and `make test` (both install first if needed).
# `make demo` installs only the runtime dependencies; `make test` adds the dev tools and the
# GPL test oracle pygambit (built from source the first time, about 5 minutes).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
BASE := $(VENV)/.installed-base
DEV := $(VENV)/.installed-dev
# ROS 2 (rclpy from PyPI wheels) lives in its own venv: its .pth hook re-executes every Python there
ROSVENV := .venv-ros
ROS := $(ROSVENV)/.installed

.PHONY: install demo test lint format bench clean ros

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(BASE): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e .
	touch $(BASE)

$(DEV): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e ".[dev,oracle]"
	touch $(DEV) $(BASE)

$(ROS): pyproject.toml
	$(PY) -m venv $(ROSVENV)
	$(ROSVENV)/bin/pip install -q --upgrade pip
	$(ROSVENV)/bin/pip install -q "ros-jazzy-rclpy[fastrtps]" ros-jazzy-std-msgs
	$(ROSVENV)/bin/pip install -q -e .
	touch $(ROS)

install: $(DEV)

ros: $(ROS)

demo: $(BASE)
	$(BIN)/hrclab demo --out results

test: $(DEV) $(ROS)
	$(BIN)/python -m pytest -n 2

lint: $(DEV)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports

format: $(DEV)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

bench: $(BASE)
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(ROSVENV) results build *.egg-info
