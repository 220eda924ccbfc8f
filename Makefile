# Two commands do everything on a fresh machine: `make demo` and `make test`.
# Each creates or reuses .venv and installs the package and its dependencies.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml study/plugin/chute_plugin.cpp | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	# compile the LAMMPS plugin (pair chute/granular, fix chute/walls) with the venv's mpicxx
	$(BIN)/python -m study.plugin
	touch $(STAMP)

install: $(STAMP)

# --resume: a second `make demo` continues (or just redraws) the first one's run
demo: $(STAMP)
	$(BIN)/chute run --out runs/demo --resume
	$(BIN)/chute figures runs/demo

test: $(STAMP)
	# pytest exits 5 when it collects no test; that is not a failure
	$(BIN)/python -m pytest -q; rc=$$?; [ $$rc -eq 0 ] || [ $$rc -eq 5 ] || exit $$rc

clean:
	rm -rf $(VENV) runs
