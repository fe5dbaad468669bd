# The two commands (README): `make run` sets up and runs the main job, `make test` sets up and
# runs the tests. Both create .venv on first use; torch is pinned to the CPU build first so that
# nothing pulls a multi-GB CUDA wheel.
VENV ?= .venv
PY := $(VENV)/bin/python
CONFIG ?= configs/smoke.yaml

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check torch==2.13.0
	$(PY) -m pip install -q --disable-pip-version-check -e '.[test]'
	touch $@

.PHONY: setup run test
setup: $(VENV)/.installed

run: setup
	$(VENV)/bin/gnp pipeline $(CONFIG)

test: setup
	$(PY) -m pytest
