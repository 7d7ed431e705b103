# The two commands of the README: `make demo` (main job) and `make test` (test suite).
VENV ?= .venv
PY := $(VENV)/bin/python
SILOWF := $(VENV)/bin/silowf
DEMO_DIR ?= runs/demo-rods

.PHONY: setup demo-setup demo test test-fast bench clean

# scripts/setup.sh: prerequisites checked, LIGGGHTS found (or apt as root), silowf installed into $(VENV);
# `setup` with the test extras, `demo-setup` with the core only (what the demo needs). docs/install.md.
setup:
	@VENV=$(VENV) bash scripts/setup.sh

demo-setup:
	@VENV=$(VENV) SILOWF_EXTRAS= bash scripts/setup.sh

# DEMO_ENGINE: the scene's own (LIGGGHTS) when it is found, else the reference engine (the same scene as
# true spherocylinders); `make demo DEMO_ENGINE=reference` chooses it.
DEMO_ENGINE = $(shell $(PY) -c "from silowf.engines.liggghts import find_binary; find_binary()" \
                2>/dev/null && echo liggghts || echo reference)
demo: demo-setup
	$(SILOWF) run campaigns/scenes/demo-rods.yaml -o $(DEMO_DIR) --overwrite --engine $(DEMO_ENGINE)
	$(SILOWF) report $(DEMO_DIR)
	$(SILOWF) fields $(DEMO_DIR)

# The test files run on TEST_WORKERS processes (pytest-xdist; one file stays on one worker, so a file's
# module-scoped runs are made once); the tests on several MPI ranks run after them, alone.
TEST_WORKERS ?= auto
test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m "not mpi" tests
	$(PY) -m pytest -q -m mpi tests

# without the slow validations and the LIGGGHTS and MPI runs: 1502 tests, 6 min on 2 idle cores (2026-12-20)
test-fast: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile -m "not slow and not engine and not mpi" tests

bench: setup  # the quick form of every speed benchmark (each prints the CPU and kernel path it used)
	$(PY) benchmarks/cg_speed.py --quick
	$(PY) benchmarks/reference_speed.py --quick
	$(PY) benchmarks/reference_vs_liggghts.py --quick
	$(PY) benchmarks/parse_speed.py

clean:
	rm -rf build $(VENV) runs
