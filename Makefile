# The two commands of the README: `make demo` (main job) and `make test` (test suite).
VENV ?= .venv
PY := $(VENV)/bin/python
SILOWF := $(VENV)/bin/silowf
DEMO_DIR ?= runs/demo-rods

.PHONY: setup demo test test-fast bench clean

setup:
	@VENV=$(VENV) bash scripts/setup.sh

demo: setup
	$(SILOWF) run campaigns/scenes/demo-rods.yaml -o $(DEMO_DIR) --overwrite
	$(SILOWF) report $(DEMO_DIR)
	$(SILOWF) fields $(DEMO_DIR)

test: setup
	$(PY) -m pytest -q tests

test-fast: setup
	$(PY) -m pytest -q -m "not slow" tests

bench: setup
	$(PY) benchmarks/run_all.py

clean:
	rm -rf build $(VENV) runs
