# KinTeach — the two commands are `make run` and `make test`; both set everything up first.
.DEFAULT_GOAL := help
SHELL := /bin/bash

VENV := .venv
BIN := $(VENV)/bin
# The system python3 when it is 3.11 or 3.12 (ur-rtde has no 3.13 wheel), else python3.12/3.11.
PYTHON ?= $(shell for p in python3 python3.12 python3.11; do \
	command -v $$p >/dev/null 2>&1 && $$p -c 'import sys; sys.exit(not (3, 11) <= sys.version_info[:2] < (3, 13))' 2>/dev/null \
	&& { echo $$p; break; }; done)
STAMP := $(VENV)/.installed
PYTEST := $(BIN)/python -m pytest
# Tests run on the offscreen Qt platform; those marked `xvfb` need a real X server.
OFFSCREEN := QT_QPA_PLATFORM=offscreen
XVFB := xvfb-run -a -s "-screen 0 1600x1000x24"
ARGS ?=
# Test workers (pytest-xdist): one per core; a file stays on one worker, so module fixtures are built once.
JOBS ?= auto
PARALLEL := -n $(JOBS) --dist loadfile

.PHONY: help setup run test test-fast bench demo package install-system-deps clean

help:
	@echo "make run      set up .venv and start KinTeach (simulation selected)"
	@echo "make test     set up .venv and run the whole test suite (GUI tests offscreen and under Xvfb)"
	@echo "make bench    run the benchmarks (JSON lines)"
	@echo "make demo     run the app headless and save screenshots of every screen to demo-output/"
	@echo "make package  build the one-folder app in dist/kinteach/ (install it with packaging/install.sh)"
	@echo "make clean    remove .venv, build/, dist/ and caches"

# Re-installs only when pyproject.toml changed or the venv is missing.
$(STAMP): pyproject.toml
	@test -n "$(PYTHON)" || { echo "No Python 3.11 or 3.12 found; install one (e.g. apt-get install python3.11 python3.11-venv)" >&2; exit 2; }
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,package]'
	@touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/kinteach --backend sim $(ARGS)

# System packages (Xvfb, Qt's X libraries) are installed when missing and we may (root/sudo).
install-system-deps:
	@bash packaging/system-deps.sh

test: $(STAMP) install-system-deps
	$(OFFSCREEN) $(PYTEST) -m "not xvfb" $(PARALLEL) $(ARGS)
	QT_QPA_PLATFORM=xcb $(XVFB) $(PYTEST) -m xvfb $(ARGS)

# Everything but the bundle build, for quick iterations.
test-fast: $(STAMP)
	$(OFFSCREEN) $(PYTEST) -m "not xvfb and not packaging" $(PARALLEL) $(ARGS)

bench: $(STAMP)
	$(OFFSCREEN) $(BIN)/python -m kinteach_gui.bench $(ARGS)

# Under Xvfb when it is installed (the 3D view is OpenGL), else offscreen (2D projections).
demo: $(STAMP)
	@if command -v xvfb-run >/dev/null 2>&1; then QT_QPA_PLATFORM=xcb $(XVFB) $(BIN)/python -m kinteach_gui.ui.demo --out demo-output; \
	else $(OFFSCREEN) $(BIN)/python -m kinteach_gui.ui.demo --out demo-output; fi

package: $(STAMP)
	$(BIN)/pyinstaller --noconfirm --log-level WARN --distpath dist --workpath build packaging/kinteach.spec
	@du -sh dist/kinteach

clean:
	rm -rf $(VENV) build dist demo-output .pytest_cache .import_linter_cache .hypothesis
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
