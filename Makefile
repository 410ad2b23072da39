# pbsensor: build / test plumbing.
#
#   make setup      install the system packages (apt), create .venv and .venv-qgis, and
#                   the pinned dev tools (ruff, mypy, codespell, pre-commit) in .venv.
#                   Idempotent: a second run only checks and takes a few seconds.
#   make lint       ruff check + ruff format --check + codespell over the whole tree.
#   make typecheck  mypy over the typed layers ([tool.mypy] in pyproject.toml).
#   make test       THE test command (README, CI): every pytest suite, slow tests too.
#   make test-fast  the library suite only, without the slow statistical tests
#                   (-m "not slow"): for the edit-test loop; `make test` runs everything.
#   make test-no-gdal  the library suite with osgeo blocked: GDAL tests must skip.
#   make format     rewrite the tree with ruff format and ruff check --fix.
#   make bench      run every benchmarks/*.py in the library env: ratios to GDAL and rpcm,
#                   thread scaling, memory; fails when a ratio target is missed.
#   make envs       print the versions installed in both envs (also done by setup).
#   make plugin     the QGIS plugin zip for "Install from ZIP", in dist/.
#
# Two interpreters, because Debian's QGIS is built on Debian's numpy 1.24:
#   .venv       library env: $(PYTHON) (CPython >= 3.11, current wheels, numpy 2)
#               + GDAL's Python bindings compiled against Debian's libgdal.
#   .venv-qgis  QGIS env: Debian's /usr/bin/python3 with --system-site-packages, so
#               QGIS 3.22 / PyQt5 / osgeo / numpy come from Debian; everything else
#               is pip-installed under requirements/qgis-constraints.txt (numpy pinned).
#
# Never export PROJ_LIB / PROJ_DATA here: it breaks rasterio's bundled PROJ.

SHELL         := bash
.SHELLFLAGS   := -euo pipefail -c
.DEFAULT_GOAL := help
MAKEFLAGS     += --no-print-directory

PYTHON     ?= python3
SYS_PYTHON ?= /usr/bin/python3
VENV       ?= .venv
QVENV      ?= .venv-qgis

PY   := $(VENV)/bin/python
QPY  := $(QVENV)/bin/python
PIP  := $(PY) -m pip --no-input
QPIP := $(QPY) -m pip --no-input
PIP_QUIET ?= -q

QGIS_CONSTRAINTS := requirements/qgis-constraints.txt
QGIS_REQUIREMENTS := requirements/qgis.txt

# proj-bin: Debian's pyproj (used by .venv-qgis via system site-packages) finds
# /usr/share/proj only through sys.prefix (the venv) or a `proj` executable on PATH;
# without it every pyproj.CRS() in .venv-qgis raises DataDirError.
# qgis: Debian's QGIS package, for `qgis_process` (the Processing provider's tests run it
# on the built zip); with --no-install-recommends it adds 6 packages and no X server:
# qgis_process runs headless under QT_QPA_PLATFORM=offscreen.  Debian's /usr/bin/qgis_process
# wrapper passes $$QGIS_OPTS of /etc/default/qgis (--noversioncheck, which qgis_process
# refuses): the tests run /usr/bin/qgis_process.bin.
# qttools5-dev-tools: Qt's lrelease, which the translation test compiles the .ts with.
APT_PACKAGES := libgdal-dev gdal-bin python3-qgis qgis-providers qgis qttools5-dev-tools \
	python3-venv proj-bin
SUDO := $(if $(filter 0,$(shell id -u)),,sudo)

# QGIS needs a Qt platform plugin and there is no display: without this, QGIS aborts
# (rc 134).  Set only on the commands that run the QGIS interpreter.
QGIS_ENV := QT_QPA_PLATFORM=offscreen

# ---------------------------------------------------------------------------- tests
# Extra arguments for every pytest run, e.g.  make test PYTEST_ARGS='-m "not slow"'
PYTEST_ARGS ?=

# The library suite again in .venv-qgis, to prove that pbsensor works with numpy 1.24 /
# scipy 1.10 / Debian's GDAL and pyproj: the plugin runs the whole core (refinement,
# RPC, footprints) in QGIS's Python.
CORE_COMPAT_TESTS ?= tests --ignore=tests/qgis

# pytest-qgis settings for tests/qgis.  They are ini options, passed here with -o
# so they apply without touching pyproject.toml (and without "unknown ini key"
# warnings in the library env):
#   qgis_gui_enabled=false  QgsApplication without GUI (offscreen anyway)
#   qgis_disable_exit=true  skip exitQgis() at session end: with GDAL/OGR objects
#                           still alive it segfaults (rc 139) after "N passed".
# Override if a test needs the GUI app, e.g. make test QGIS_PYTEST_OPTS='-o qgis_disable_exit=true'
QGIS_PYTEST_OPTS ?= -o qgis_gui_enabled=false -o qgis_disable_exit=true

# Every pytest run fails its target on any non-zero status; that includes 5 ("no
# tests collected"), so a suite that exists but collects nothing fails `make test`.

.PHONY: help setup system-packages envs lint format typecheck test test-fast test-no-gdal \
	test-lib test-compat test-qgis bench

help:
	@sed -n '3,/^#$$/p' Makefile | sed -e '$$d' -e 's/^# \{0,1\}//'

# ---------------------------------------------------------------------------- setup
setup: system-packages $(VENV)/.setup-done $(QVENV)/.setup-done
	@$(MAKE) envs

# apt-get only for what is missing (dpkg -s is fast), so a re-run needs no network.
system-packages:
	@missing=""; \
	for p in $(APT_PACKAGES); do \
	  dpkg -s "$$p" >/dev/null 2>&1 || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo ">> apt-get install$$missing"; \
	  $(SUDO) apt-get update -q; \
	  $(SUDO) env DEBIAN_FRONTEND=noninteractive \
	    apt-get install -y -q --no-install-recommends $$missing; \
	else \
	  echo ">> system packages present: $(APT_PACKAGES)"; \
	fi

# The stamp files inside the venvs make a re-run of setup fast; they are redone
# when pyproject.toml, the requirement files or this Makefile change.  Delete the
# venv (or its .setup-done) to force a rebuild.

# Library env.  GDAL's bindings: no wheel on PyPI, so pip builds the sdist of the
# version matching Debian's libgdal.  It must see numpy while building, or it
# silently builds without osgeo._gdal_array: hence --no-build-isolation (numpy,
# setuptools and wheel installed first) and --no-cache-dir / --no-binary (never a
# cached or found wheel).  Skipped when a working build of that version is there.
$(VENV)/.setup-done: pyproject.toml Makefile | system-packages
	@echo ">> library env $(VENV) from $(PYTHON)"
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -c 'import sys; assert sys.version_info >= (3, 11), sys.version'
	$(PIP) install $(PIP_QUIET) --upgrade pip setuptools wheel
	$(PIP) install $(PIP_QUIET) numpy
	$(PIP) install $(PIP_QUIET) -e '.[test,qp,dev,catalog,bench,fast]'
	@gv="$$(gdal-config --version)"; \
	if $(PY) -c "import sys; from osgeo import gdal, gdal_array; sys.exit(gdal.__version__ != '$$gv')" 2>/dev/null; then \
	  echo ">> GDAL $$gv Python bindings already built"; \
	else \
	  echo ">> building GDAL $$gv Python bindings against Debian's libgdal"; \
	  $(PIP) install $(PIP_QUIET) --no-build-isolation --no-cache-dir --no-binary gdal \
	    --force-reinstall --no-deps "gdal==$$gv"; \
	fi
	$(PY) -c 'from osgeo import gdal, gdal_array; print(">> osgeo", gdal.__version__, "with gdal_array")'
	touch $@

# QGIS env.  Debian's numpy must stay: check that the constraint file pins exactly
# the installed python3-numpy, then install everything under that constraint.
$(QVENV)/.setup-done: pyproject.toml Makefile $(QGIS_CONSTRAINTS) $(QGIS_REQUIREMENTS) | system-packages
	@echo ">> QGIS env $(QVENV) from $(SYS_PYTHON) (system site-packages)"
	@deb="$$(dpkg-query -W -f='$${Version}' python3-numpy | sed -e 's/^[0-9]*://' -e 's/[-+].*//')"; \
	pin="$$(sed -n 's/^numpy==\([^ ]*\).*/\1/p' $(QGIS_CONSTRAINTS))"; \
	if [ "$$deb" != "$$pin" ]; then \
	  echo "ERROR: Debian's python3-numpy is $$deb but $(QGIS_CONSTRAINTS) pins numpy==$$pin" >&2; \
	  exit 1; \
	fi
	test -x $(QPY) || $(SYS_PYTHON) -m venv --system-site-packages $(QVENV)
	$(QPIP) install $(PIP_QUIET) --upgrade pip
	$(QPIP) install $(PIP_QUIET) -c $(QGIS_CONSTRAINTS) -e '.[test,qp]' -r $(QGIS_REQUIREMENTS)
	touch $@

# Import checks + versions of both envs; fails if an env is broken.
envs:
	@echo ">> $(VENV):"
	@$(PY) -c 'import importlib.metadata as m, sys; \
	from osgeo import gdal, gdal_array; import numpy, scipy, pyproj, shapely, rasterio, qpsolvers, osqp, pbsensor; \
	print("   python", sys.version.split()[0], *(f"{p} {m.version(p)}" for p in \
	  ("numpy", "scipy", "pyproj", "shapely", "rasterio", "qpsolvers", "osqp", "numba", "pytest", \
	   "ruff", "mypy", "codespell", "pre-commit")), \
	  f"gdal {gdal.__version__}", sep=" | ")'
	@echo ">> $(QVENV):"
	@$(QGIS_ENV) $(QPY) -c 'import importlib.metadata as m, sys; \
	import qgis.core, numpy, scipy, osgeo.gdal, pyproj, shapely, rasterio, qpsolvers, osqp, pbsensor; \
	from osgeo import gdal_array; \
	print("   python", sys.version.split()[0], *(f"{p} {m.version(p)}" for p in \
	  ("numpy", "scipy", "pyproj", "shapely", "rasterio", "qpsolvers", "osqp", "pytest", "pytest-qgis")), \
	  f"gdal {osgeo.gdal.__version__}", f"qgis {qgis.core.Qgis.QGIS_VERSION}", sep=" | "); \
	assert numpy.__version__.startswith("1.24."), f"numpy {numpy.__version__}: QGIS needs 1.24"'

# ---------------------------------------------------------------------------- lint
# The checkers come from .venv (pyproject.toml's `dev` extra, pinned), so every machine
# and CI report the same.  Their configuration: [tool.ruff], [tool.codespell] and
# [tool.mypy] in pyproject.toml.  ruff skips what .gitignore lists (the venvs).
RUFF      := $(VENV)/bin/ruff
MYPY      := $(VENV)/bin/mypy
CODESPELL := $(VENV)/bin/codespell
NEED_TOOLS = @test -x $(RUFF) -a -x $(MYPY) -a -x $(CODESPELL) || \
	{ echo "ERROR: no dev tools in $(VENV): run 'make setup' first" >&2; exit 1; }

# All three checks run, then the target fails if any of them failed.
lint:
	$(NEED_TOOLS)
	@failed=""; \
	echo ">> ruff check"; $(RUFF) check . || failed="$$failed ruff-check"; \
	echo ">> ruff format --check"; $(RUFF) format --check . || failed="$$failed ruff-format"; \
	echo ">> codespell"; $(CODESPELL) || failed="$$failed codespell"; \
	if [ -n "$$failed" ]; then echo "make lint: FAILED:$$failed" >&2; exit 1; fi; \
	echo ">> lint clean"

format:
	$(NEED_TOOLS)
	$(RUFF) format .
	$(RUFF) check --fix .

# The files checked are listed in [tool.mypy] (the layers errors/enums/_batch up to io/).
typecheck:
	$(NEED_TOOLS)
	@echo ">> mypy (typed layers, see [tool.mypy] in pyproject.toml)"
	$(MYPY)

# ---------------------------------------------------------------------------- test
# Runs all three suites even if one fails, then fails if any failed.
test:
	@test -x $(PY) -a -x $(QPY) || { echo "ERROR: run 'make setup' first" >&2; exit 1; }
	@failed=""; \
	$(MAKE) test-lib    || failed="$$failed test-lib"; \
	$(MAKE) test-compat || failed="$$failed test-compat"; \
	$(MAKE) test-qgis   || failed="$$failed test-qgis"; \
	if [ -n "$$failed" ]; then echo "make test: FAILED:$$failed" >&2; exit 1; fi

# The library suite without the tests marked @pytest.mark.slow (long statistical runs).
test-fast:
	@test -x $(PY) || { echo "ERROR: run 'make setup' first" >&2; exit 1; }
	@echo ">> pytest (library env $(VENV)), slow tests deselected: tests --ignore=tests/qgis -m 'not slow'"
	$(PY) -m pytest -q tests --ignore=tests/qgis -m "not slow" $(PYTEST_ARGS)

# The library suite as on a machine without GDAL's Python bindings: a blocker package
# `osgeo` first on PYTHONPATH fails to import exactly like a missing module, so every
# test that needs osgeo must skip (pytest.importorskip), never fail.  Not part of `make
# test`; run it after adding a test that uses GDAL/OGR.  The slow tests (the statistical
# runs, the large part of the hostile corpus) run once, in test-lib.
NO_GDAL_DIR := $(VENV)/no-gdal
test-no-gdal:
	@test -x $(PY) || { echo "ERROR: run 'make setup' first" >&2; exit 1; }
	@mkdir -p $(NO_GDAL_DIR)/osgeo
	@printf '%s\n' "raise ModuleNotFoundError(\"No module named 'osgeo' (blocked by make test-no-gdal)\", name='osgeo')" \
	  > $(NO_GDAL_DIR)/osgeo/__init__.py
	@echo ">> pytest (library env $(VENV), osgeo blocked): tests --ignore=tests/qgis"
	PYTHONPATH=$(NO_GDAL_DIR)$${PYTHONPATH:+:$$PYTHONPATH} $(PY) -m pytest -q tests --ignore=tests/qgis -m "not slow" $(PYTEST_ARGS)

# Library suite: everything except tests/qgis, in .venv.
test-lib:
	@echo ">> pytest (library env $(VENV)): tests --ignore=tests/qgis"
	$(PY) -m pytest -q tests --ignore=tests/qgis $(PYTEST_ARGS)

# numpy-1.24 compatibility: the GDAL-free core tests in .venv-qgis (pytest-qgis off);
# the slow tests run once, in test-lib.
test-compat:
ifneq ($(strip $(CORE_COMPAT_TESTS)),)
	@echo ">> pytest (QGIS env $(QVENV), numpy 1.24 compat): $(CORE_COMPAT_TESTS)"
	$(QGIS_ENV) $(QPY) -m pytest -q -p no:cacheprovider -p no:pytest_qgis -m "not slow" $(CORE_COMPAT_TESTS) $(PYTEST_ARGS)
else
	@echo ">> numpy 1.24 compat suite skipped (CORE_COMPAT_TESTS is empty)"
endif

# QGIS suite: tests/qgis in .venv-qgis with pytest-qgis, if the folder exists.
test-qgis:
ifneq ($(wildcard tests/qgis),)
	@echo ">> pytest (QGIS env $(QVENV)): tests/qgis"
	$(QGIS_ENV) $(QPY) -m pytest -q tests/qgis -p no:cacheprovider $(QGIS_PYTEST_OPTS) $(PYTEST_ARGS)
else
	@echo ">> QGIS suite skipped: no tests/qgis"
endif

# ---------------------------------------------------------------------------- bench
# Every script runs even if one misses a target; then the target fails if any did.
bench:
	@shopt -s nullglob; files=(benchmarks/*.py); \
	if [ $${#files[@]} -eq 0 ]; then echo ">> no benchmarks/*.py"; exit 0; fi; \
	failed=""; \
	for f in "$${files[@]}"; do \
	  echo ">> $(PY) $$f"; $(PY) "$$f" || failed="$$failed $$f"; \
	done; \
	if [ -n "$$failed" ]; then echo "make bench: MISSED in:$$failed" >&2; exit 1; fi

# ---------------------------------------------------------------------------- plugin
# The QGIS plugin zip for "Install from ZIP": dist/pushbroom_qgis-<version>.zip with
# metadata.txt, LICENSE and the pbsensor core vendored as the plugin's subpackage
# (pushbroom_qgis/_vendor/pbsensor), from the files git tracks only.
#   make plugin PLUGIN_ARGS='--release --set email=... --set repository=...'
#   make plugin-install QGIS_PLUGINS=~/.local/share/QGIS/QGIS3/profiles/default/python/plugins
PLUGIN_ARGS ?=
QGIS_PLUGINS ?= $(HOME)/.local/share/QGIS/QGIS3/profiles/default/python/plugins
.PHONY: plugin plugin-install
plugin:
	$(SYS_PYTHON) scripts/build_plugin.py -o dist $(PLUGIN_ARGS)

plugin-install:
	$(SYS_PYTHON) scripts/build_plugin.py -o dist $(PLUGIN_ARGS) --install "$(QGIS_PLUGINS)"
