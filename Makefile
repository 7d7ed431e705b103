# The two commands of the README: `make demo` (main job) and `make test` (test suite).
VENV ?= .venv
PY := $(VENV)/bin/python
SILOWF := $(VENV)/bin/silowf
DEMO_DIR ?= runs/demo-rods

.PHONY: setup demo-setup demo test test-fast bench docs clean

# scripts/setup.sh: prerequisites checked, LIGGGHTS found (or apt as root), silowf installed into $(VENV);
# `setup` with the test extras, `demo-setup` with the core only (what the demo needs). docs/install.md.
setup:
	@VENV=$(VENV) bash scripts/setup.sh

demo-setup:
	@VENV=$(VENV) SILOWF_EXTRAS= bash scripts/setup.sh

# DEMO_ENGINE: the scene's own (LIGGGHTS) when it is found, else the reference engine (the same scene as
# true spherocylinders); `make demo DEMO_ENGINE=reference` chooses it.
DEMO_ENGINE = $(shell $(PY) -c "from silowf.engines.liggghts.runtime import find_binary; find_binary()" \
                2>/dev/null && echo liggghts || echo reference)
demo: demo-setup
	$(SILOWF) run campaigns/scenes/demo-rods.yaml -o $(DEMO_DIR) --overwrite --engine $(DEMO_ENGINE)
	$(SILOWF) report $(DEMO_DIR)
	$(SILOWF) fields $(DEMO_DIR)

# The tests run on TEST_WORKERS processes (pytest-xdist, --dist loadgroup): each test goes to whichever worker is
# free, except the tests sharing a module- or session-scoped run, which tests/conftest.py sends to one worker (so
# that run is made once); the files holding slow or engine tests start first. The tests on several MPI ranks run
# after them, alone.
TEST_WORKERS ?= auto
test: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m "not mpi" tests
	$(PY) -m pytest -q -m mpi tests

# without the slow tests (engine runs, real campaigns, figure sets, the wheel: ~3 CPU-s or more each), the LIGGGHTS
# runs and the MPI runs: the unit, refusal and contract tests (aim: ≤ 3 min on 2 idle cores). Where the time goes: add
# --cpu-report=FILE (tests/cpu_time.py: wall and CPU s of every test, its engines' included, as CSV).
test-fast: setup
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadgroup -m "not slow and not engine and not mpi" tests

bench: setup  # the quick form of every speed benchmark (each prints the CPU and kernel path it used)
	$(PY) benchmarks/cg_speed.py --quick
	$(PY) benchmarks/reference_speed.py --quick
	$(PY) benchmarks/reference_vs_liggghts.py --quick
	$(PY) benchmarks/parse_speed.py

# the reference site (docs/conf.py): the guides of docs/ and the API pages generated from the docstrings, warnings
# as errors (the `docs` extra, part of `test`); open build/docs/index.html
docs:
	$(PY) -m sphinx -W --keep-going -b html docs build/docs

clean:
	rm -rf build $(VENV) runs
