# The two commands (README): `make run` sets up and runs the main job, `make test` sets up and
# runs the tests. Both create .venv on first use and install torch==2.13.0 first, from the index
# pip is set up for: from PyPI on Linux that is the CUDA build (GBs of nvidia-* wheels).
# TORCH_INDEX=https://download.pytorch.org/whl/cpu picks the CPU build.
VENV ?= .venv
TORCH_INDEX ?=
PY := $(VENV)/bin/python
CONFIG ?= configs/smoke.yaml

$(VENV)/.installed: pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX)) torch==2.13.0
	$(PY) -m pip install -q --disable-pip-version-check -e '.[test]'
	touch $@

.PHONY: setup run test
setup: $(VENV)/.installed

run: setup
	$(VENV)/bin/gnp pipeline $(CONFIG)

# The suite runs on two processes (pytest-xdist), each test file on one, so module fixtures are built once.
test: setup
	$(PY) -m pytest -n 2 --dist loadfile
