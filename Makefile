# gaitlab: the common commands. `make help` lists them.
UV ?= $(shell command -v uv 2>/dev/null || echo .venv/bin/uv)
PY := .venv/bin/python
export PATH := $(CURDIR)/.venv/bin:$(PATH)

.PHONY: help install browser run test test-fast lint format bench clean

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
	.venv/bin/pytest -q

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

clean:
	rm -rf .venv .pytest_cache .ruff_cache .mypy_cache var
