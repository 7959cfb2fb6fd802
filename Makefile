# The two commands of the README: `make demo` (the main job) and `make test`.
# Both install first; installing again is a no-op when nothing changed.
# The virtual environment scripts/install.sh makes where the system Python is externally
# managed (PEP 668), else the python3 on PATH.
PYTHON ?= $(shell test -x .venv/bin/python && echo .venv/bin/python || echo python3)
export MUJOCO_GL ?= egl

.PHONY: install demo test lint bench

install:
	bash scripts/install.sh

demo: install
	$(PYTHON) -m bonnie_env.demo

test: install lint
	$(PYTHON) -m pytest -q

lint:
	$(PYTHON) -m ruff check .

bench: install
	$(PYTHON) benchmarks/wbc_solvers.py
	$(PYTHON) benchmarks/env_step.py
