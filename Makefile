# fsi_dlm: set-up, demo, tests, docs and benchmarks.
#
#   make demo    create .venv if needed, run the channel/bar demo on 2 MPI ranks
#   make test    create .venv if needed, ruff, lint-imports, the docs, pytest in
#                serial, then on 2 MPI ranks
#   make docs    create .venv if needed, build the guide and the API reference
#                (Sphinx, warnings are errors) into docs/_build/html
#   make bench   create .venv if needed, run benchmarks/run.py
#
# The first call creates .venv with Python >= 3.12 and installs the project
# (editable) with the `wheels` extra (dolfinx 0.11 + PETSc + MUMPS + MPICH as one
# PyPI wheel), the `test` extra and the `docs` extra.  Later calls reinstall
# nothing until pyproject.toml changes (stamp file .venv/.installed).
#
# Override the interpreter used to create .venv with  make PYTHON=/path/to/python3.12 ...

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
.DEFAULT_GOAL := help
MAKEFLAGS += --no-print-directory

VENV  := .venv
BIN   := $(CURDIR)/$(VENV)/bin
STAMP := $(VENV)/.installed
NP    ?= 2
# Seconds the parallel test run may take.  A test that fails on one rank
# before a collective call leaves the other ranks waiting forever; the limit
# turns that into a failure (exit status 124) instead of a hung CI job.
TEST_TIMEOUT ?= 1200

# Anything the recipes start (tests that spawn python or mpirun) finds the
# venv's python, ruff, pytest and (MPICH) mpirun first.
export PATH := $(BIN):$(PATH)
# 2-core machines run one MPI rank per core: no threaded BLAS/OpenMP on top.
export OMP_NUM_THREADS := 1
export OPENBLAS_NUM_THREADS := 1
export PYTHONUNBUFFERED := 1
export PIP_DISABLE_PIP_VERSION_CHECK := 1

# Candidates, in order, for the interpreter that creates .venv.  pyenv shims
# such as python3.12 may exist on PATH and still fail, so each one is run and
# must report >= 3.12 before it is used.
PYTHON ?=
PYENV_ROOT_DIR := $(or $(shell pyenv root 2>/dev/null),$(HOME)/.pyenv)
PY_CANDIDATES := $(PYTHON) python3.13 python3.12 python3 \
	$(sort $(wildcard $(PYENV_ROOT_DIR)/versions/3.13*/bin/python3)) \
	$(sort $(wildcard $(PYENV_ROOT_DIR)/versions/3.12*/bin/python3))

# Commands are spelled with their .venv/bin/ path so that what make prints is
# what runs (and what the README shows).
PY     := $(VENV)/bin/python
MPIRUN := $(VENV)/bin/mpirun -n $(NP)

.PHONY: help venv demo test lint docs bench clean

help:
	@echo "make demo    run demos/channel_bar.py on $(NP) MPI ranks (writes results/)"
	@echo "make test    ruff + lint-imports + docs + pytest (serial, then $(NP) MPI ranks)"
	@echo "make docs    build the guide and the API reference into docs/_build/html"
	@echo "make bench   run benchmarks/run.py"
	@echo "make clean   remove .venv and caches (results/ is kept)"
	@echo "(each target first creates .venv and installs the project if needed)"

venv: $(STAMP)

# The venv's own python must already exist: a venv made from a too-old
# interpreter is refused rather than silently reused.
$(STAMP): pyproject.toml
	@if [ ! -x $(PY) ]; then \
	  found=; \
	  for c in $(PY_CANDIDATES); do \
	    if "$$c" -c 'import sys; sys.exit(sys.version_info < (3, 12))' >/dev/null 2>&1; then \
	      echo "==> creating $(VENV) with $$c ($$("$$c" --version 2>&1))"; \
	      if "$$c" -m venv $(VENV); then found=$$c; break; fi; \
	      echo "    ($$c -m venv failed, trying the next interpreter)"; rm -rf $(VENV); \
	    fi; \
	  done; \
	  if [ -z "$$found" ]; then \
	    echo "error: no working Python >= 3.12 found: install one (e.g. 'pyenv install 3.12', or apt-get install python3.12-venv / python3-venv), or pass make PYTHON=/path/to/python3.12" >&2; \
	    exit 1; \
	  fi; \
	fi
	@$(PY) -c 'import sys; sys.exit(sys.version_info < (3, 12))' || \
	  { echo "error: $(VENV) uses $$($(PY) --version 2>&1) (< 3.12): remove $(VENV) and rerun make" >&2; exit 1; }
	@echo "==> installing fsi_dlm (editable) with extras [wheels,test,docs] into $(VENV)"
	@$(PY) -m pip install --quiet --upgrade pip
	@$(PY) -m pip install --quiet -e ".[wheels,test,docs]"
	@touch $(STAMP)
	@echo "==> $(VENV) ready"

demo: venv
	$(MPIRUN) $(PY) demos/channel_bar.py

lint: venv
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/lint-imports

# The API pages are generated afresh each time (docs/_autosummary): a module that was
# moved or removed must not leave a stale page behind.  -W: any warning fails.
docs: venv
	rm -rf docs/_autosummary
	$(VENV)/bin/sphinx-build -W --keep-going -E -q -b html docs docs/_build/html

test: lint docs
	$(PY) -m pytest -q tests
	timeout -k 10 $(TEST_TIMEOUT) $(MPIRUN) $(PY) -m mpi4py -m pytest -q -p no:cacheprovider tests -x

bench: venv
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache docs/_build docs/_autosummary
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
