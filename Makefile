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

bench: setup  # the quick form of every speed benchmark (each prints the CPU and kernel path it used)
	$(PY) benchmarks/cg_speed.py --quick
	$(PY) benchmarks/reference_speed.py --quick
	$(PY) benchmarks/reference_vs_liggghts.py --quick
	$(PY) benchmarks/parse_speed.py

clean:
	rm -rf build $(VENV) runs
