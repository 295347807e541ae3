# gaitlab: the common commands. `make help` lists them.
UV ?= $(shell command -v uv 2>/dev/null || echo .venv/bin/uv)
PY := .venv/bin/python
export PATH := $(CURDIR)/.venv/bin:$(PATH)

.PHONY: help install browser run test test-fast lint format bench mutants clean

help:
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed 's/:.*## /\t/'

.venv/bin/python:
	python3 -m venv .venv
	.venv/bin/pip install --quiet --upgrade pip uv

install: .venv/bin/python ## create .venv with the locked dependencies
	$(UV) sync --frozen --all-extras --python .venv/bin/python

browser: ## install Debian's Chromium for the browser tests (needs root)
	@command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium >/dev/null)

run: install ## start the API, a worker and the dashboard on the embedded default
	.venv/bin/gaitlab up

test: install browser ## run the whole test suite
	.venv/bin/pytest -q -n 2 --dist loadfile

test-fast: ## unit tests only, no install step
	.venv/bin/pytest -q -m "not slow and not browser"

lint: ## ruff and mypy
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .
	.venv/bin/mypy

format:
	.venv/bin/ruff format .
	.venv/bin/ruff check --fix .

bench: ## print the speed ratios (simulation, optimizer, service)
	.venv/bin/python -m bench.sim_speed
	.venv/bin/python -m bench.optimizer_speedup
	.venv/bin/python -m bench.service_throughput
	.venv/bin/python -m bench.service_api
	.venv/bin/python -m bench.gaits

MUTATED := worker/sim/muscles.py,worker/sim/metabolics.py,worker/sim/objective.py
MUTANT_TESTS := tests/sim/test_table.py tests/sim/test_equations.py tests/sim/test_objective.py \
	tests/sim/test_metabolics.py tests/sim/test_muscles.py
mutants: ## mutation testing of the muscle, metabolic and objective equations (long; not in CI)
	rm -f .mutmut-cache
	-.venv/bin/mutmut run --paths-to-mutate $(MUTATED) --tests-dir tests/sim --no-progress \
		--runner "env NUMBA_DISABLE_JIT=1 .venv/bin/python -m pytest -x -q -p no:cacheprovider \
		-p no:schemathesis -p no:hypothesispytest -p no:playwright -p no:anyio -p no:base_url \
		$(MUTANT_TESTS)"
	.venv/bin/mutmut results

clean:
	rm -rf .venv .pytest_cache .ruff_cache .mypy_cache var
