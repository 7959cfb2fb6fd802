# The two commands of the README: `make demo` (the main job) and `make test`.
# Both install first; installing again is a no-op when nothing changed.
# Everything runs in the project's virtual environment, .venv, which scripts/install.sh makes.
# `make PYTHON=/path/to/python test` installs into and runs that interpreter instead.
PYTHON ?= .venv/bin/python
export PYTHON

.PHONY: install demo test lint bench

install:
	bash scripts/install.sh

demo: install
	$(PYTHON) -m bonnie_env.demo

# -n auto: one pytest worker per core (pytest-xdist); --dist loadfile keeps a file's tests, and
# its module fixtures, on one worker. At most 8: the run's long pole is its longest file (the
# training and kill tests), not the core count, and each worker holds 0.5 GB or more (torch, MuJoCo,
# the compiled kernels), which a many-core machine with little memory per core may not have.
test: install lint
	$(PYTHON) -m pytest -q -n auto --maxprocesses 8 --dist loadfile

lint:
	$(PYTHON) -m ruff check .

bench: install
	$(PYTHON) benchmarks/wbc_solvers.py
	$(PYTHON) benchmarks/env_step.py
	$(PYTHON) benchmarks/locomotion_tick.py
	$(PYTHON) benchmarks/estimation.py
	$(PYTHON) benchmarks/realtime_loop.py
