# ilcourse: two commands do all set-up on a fresh machine.
#   make lab    opens the course in JupyterLab (127.0.0.1 only)
#   make test   runs lint, unit tests and every notebook (make test-fast: unit tests only)
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
LOCK := requirements/lock.txt
STUDENT_LOCK := requirements/student.lock
STAMP := $(VENV)/.ilcourse-installed
STUDENT_STAMP := $(VENV)/.ilcourse-student-installed
JUPYTER_ARGS ?=
PYTEST_ARGS ?=
# Two workers fit a 2-core laptop; --dist loadfile keeps each notebook's cells on one worker.
WORKERS ?= 2

.PHONY: setup lab test test-fast lint notebooks-clean bench lock student grade clean

setup: $(STAMP)

# Re-installs only when the lock or the package metadata changed: a second `make setup`
# with an unchanged lock does nothing and takes well under a second.
$(STAMP): $(LOCK) pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r $(LOCK)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STAMP) $(STUDENT_STAMP)

# What `make lab` needs: the student lock only (a subset of the full lock, with the same pins, so
# after `make setup` this installs nothing).
$(STUDENT_STAMP): $(STUDENT_LOCK) pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r $(STUDENT_LOCK)
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps -e .
	@touch $(STUDENT_STAMP)

# 127.0.0.1 only: the course's kernels run code, so the server must not be reachable from the
# network. The login token is kept (the default). Jupyter refuses to run as root unless told to.
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root,)
lab: $(STUDENT_STAMP)
	$(VENV)/bin/jupyter lab --ServerApp.ip=127.0.0.1 --ServerApp.root_dir=notebooks $(ROOT_FLAG) $(JUPYTER_ARGS)

# ruff (the package, tests, scripts and the notebooks: notebooks/ruff.toml), the import-linter contracts of
# pyproject.toml (the one-way layers; algorithms import only what they extend), then the type checker on the
# package ([tool.mypy] in pyproject.toml).
lint: setup notebooks-clean
	$(VENV)/bin/ruff check ilcourse tests benchmarks grading hub deploy book tools templates notebooks
	$(VENV)/bin/lint-imports --no-logo --cache-dir artifacts/.import_linter_cache
	$(VENV)/bin/mypy ilcourse

# Notebooks are committed without outputs (students run them; a diff shows only what changed).
notebooks-clean: setup
	@$(PY) -c "import glob, json, sys; \
	bad = [f for f in sorted(glob.glob('notebooks/*.ipynb')) if any(c.get('outputs') or c.get('execution_count') \
	       for c in json.load(open(f, encoding='utf-8'))['cells'] if c['cell_type'] == 'code')]; \
	sys.exit('committed with outputs (clear them: jupyter nbconvert --clear-output --inplace): ' + ' '.join(bad) if bad else 0)"

# Everything, in one pytest call: unit tests, integration tests (lab, browser, grading) and every
# notebook once with nbval. Ends with the 15 slowest tests and cells, then each notebook's total.
test: setup lint
	@start=$$(date +%s); \
	MPLBACKEND=Agg PYTHONHASHSEED=0 $(VENV)/bin/pytest -n $(WORKERS) --dist loadfile --durations=15 \
	  --nbval-lax --nbval-current-env tests notebooks $(PYTEST_ARGS); status=$$?; \
	echo "make test: suite took $$(( $$(date +%s) - start )) s"; exit $$status

# Unit tests only: no notebooks, no integration tests (tests/conftest.py marks those); < 90 s.
test-fast: setup
	@start=$$(date +%s); \
	MPLBACKEND=Agg PYTHONHASHSEED=0 $(VENV)/bin/pytest -n $(WORKERS) --dist loadfile --durations=15 \
	  -m "not integration" tests $(PYTEST_ARGS); status=$$?; \
	echo "make test-fast: unit tests took $$(( $$(date +%s) - start )) s"; exit $$status

bench: setup
	MPLBACKEND=Agg $(PY) benchmarks/bench_reacher.py
	MPLBACKEND=Agg $(PY) benchmarks/bench_pushbox.py

# Regenerate the pinned locks from pyproject's ranges in throw-away venvs: the full lock (tests,
# site, grading), then the student lock (notebooks, grading, datasets extras) constrained by it,
# so every student pin equals the full lock's. torch is pinned by hand to 2.13.0 (pip freeze
# prints 2.13.0+cpu, which only a CPU index has).
FREEZE = pip freeze --exclude-editable | grep -v '^ilcourse' | sed -E 's/^torch==.*/torch==2.13.0/'
lock:
	rm -rf artifacts/lock-venv artifacts/student-lock-venv
	$(PYTHON) -m venv artifacts/lock-venv
	artifacts/lock-venv/bin/pip install --quiet torch==2.13.0
	artifacts/lock-venv/bin/pip install --quiet -c requirements/constraints.txt -e '.[notebooks,dev,grading,datasets,book,hub]'
	artifacts/lock-venv/bin/$(FREEZE) > $(LOCK)
	$(PYTHON) -m venv artifacts/student-lock-venv
	artifacts/student-lock-venv/bin/pip install --quiet -c $(LOCK) -c requirements/constraints.txt torch==2.13.0 -e '.[notebooks,grading,datasets]'
	{ sed -n '/^#/p' $(STUDENT_LOCK); artifacts/student-lock-venv/bin/$(FREEZE); } > $(STUDENT_LOCK).new
	mv $(STUDENT_LOCK).new $(STUDENT_LOCK)
	rm -rf artifacts/lock-venv artifacts/student-lock-venv
	@echo "wrote $(LOCK) and $(STUDENT_LOCK)"

# Graded labs (grading/README.md): the student release of every notebook with exercises,
# and grading a folder of submitted notebooks into artifacts/grades/scores.csv.
SUBMISSIONS ?=
TIMEOUT ?= 600
MEMORY_MB ?= 4096

student: setup
	MPLBACKEND=Agg $(PY) grading/release.py --notebooks notebooks --out artifacts --workers $(WORKERS)

# The course tree students get (grading/README.md "The student course tree"): the student
# notebooks, the package, the lock, a student README and Makefile. DEST must be new or empty
# (or a tree this target wrote).
DEST ?=
.PHONY: student-repo
student-repo: setup
	@test -n "$(DEST)" || { echo "usage: make student-repo DEST=folder"; exit 2; }
	MPLBACKEND=Agg $(PY) grading/release.py --notebooks notebooks --out artifacts --workers $(WORKERS) \
	  --student-repo "$(DEST)"

grade: setup
	@test -n "$(SUBMISSIONS)" || { echo "usage: make grade SUBMISSIONS=folder [TIMEOUT=600]"; exit 2; }
	$(PY) grading/grade.py "$(SUBMISSIONS)" --autograders artifacts/autograder \
	  --out artifacts/grades --timeout $(TIMEOUT) --memory-mb $(MEMORY_MB) --workers $(WORKERS)

# The executed course website, offline (book/build.py): -> artifacts/book/_build/html/index.html.
# Executions are cached: a rebuild re-executes only the notebooks that changed. MathJax is served
# by the site; the first build fetches it once with npm unless django-static-mathjax is installed.
# The cache is keyed by each notebook's code: after changing the PACKAGE, re-execute everything
# with `make book BOOK_ARGS=--execute=force`.
BOOK_ARGS ?=
.PHONY: book reproduce course-repo

# Write pyproject's [project.urls] Repository into every notebook's Colab set-up cell.
course-repo: setup
	$(PY) tools/course_repo.py

book: setup
	$(PY) book/build.py $(BOOK_ARGS)

# Same seed, same numbers: execute every notebook twice and print every text output that differs.
reproduce: setup
	MPLBACKEND=Agg PYTHONHASHSEED=0 $(PY) tools/reproduce.py notebooks/*.ipynb

clean:
	rm -rf $(VENV) artifacts .pytest_cache .ruff_cache

# A lab room on one machine (hub/README.md): JupyterHub for the roster, each student their own OS
# user (run as root: it creates the accounts), the student tree handed out by nbgitpuller links
# (printed, one per notebook). HUB_URL is where it listens: 127.0.0.1 unless you choose a LAN
# address (then give HUB_ARGS="--ssl-cert C --ssl-key K").
HUB_URL ?= http://127.0.0.1:8000
HUB_ROSTER ?= hub/roster.csv
HUB_TREE ?= artifacts/student-tree
HUB_DIR ?= /srv/ilcourse-hub
HUB_HOMES ?= /home
HUB_ARGS ?=
.PHONY: hub collect
hub: setup
	@test -x hub/node_modules/.bin/configurable-http-proxy || (cd hub && npm ci --no-audit --no-fund)
	@test -d "$(HUB_TREE)" || $(MAKE) student-repo DEST="$(HUB_TREE)"
	$(PY) hub/hub.py start --roster "$(HUB_ROSTER)" --tree "$(HUB_TREE)" --url "$(HUB_URL)" \
	  --state "$(HUB_DIR)/state" --public "$(HUB_DIR)" --homes "$(HUB_HOMES)" $(HUB_ARGS)

# Each student's notebooks from their home into artifacts/submissions/<student>/ (what make grade
# reads), graded as the unprivileged account ilgrader, feedback written back into each home, and
# the per-exercise table (artifacts/grades/exercises.csv). HUB_ASSIGNMENTS="00_welcome ..." limits
# it to those assignments (notebook stems), e.g. this week's; empty: every assignment.
HUB_ASSIGNMENTS ?=
collect: setup
	$(PY) hub/collect.py --roster "$(HUB_ROSTER)" --out artifacts/submissions --grade \
	  $(if $(strip $(HUB_ASSIGNMENTS)),--assignments $(HUB_ASSIGNMENTS)) \
	  --autograders artifacts/autograder --grades artifacts/grades \
	  --python "$(HUB_DIR)/env/bin/python" --timeout $(TIMEOUT) --memory-mb $(MEMORY_MB)
