# The two commands of the README: `make demo` (the main job) and `make test`.
# Both install first; installing again is a no-op when nothing changed.
PYTHON ?= python3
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
