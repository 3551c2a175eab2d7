# The imitation-learning course, student copy. Two commands (README.md):
#   make lab    installs what the course needs (once) and opens the notebooks in JupyterLab
#   make test   checks that the course package works on this machine
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
LOCK := requirements/lock.txt
STAMP := $(VENV)/.ilcourse-installed
JUPYTER_ARGS ?=

.PHONY: setup lab test clean

setup: $(STAMP)

# Installs the pinned versions once; again only when the lock or pyproject.toml changed.
$(STAMP): $(LOCK) pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r $(LOCK)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STAMP)

# 127.0.0.1 only: a notebook runs code, so the server must not be reachable from the network.
# Open the address it prints (it has a login token). Jupyter refuses root unless told.
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root,)
lab: setup
	$(VENV)/bin/jupyter lab --ServerApp.ip=127.0.0.1 --ServerApp.root_dir=notebooks $(ROOT_FLAG) $(JUPYTER_ARGS)

# A smoke test of the package: the environments, an expert, a short training, the grader.
# (Plain Python: the student lock has no pytest; pytest runs the same file too.)
test: setup
	MPLBACKEND=Agg $(PY) tests/test_smoke.py

clean:
	rm -rf $(VENV)
