# ALEC Lab — the two commands: `make run` and `make test`. Both set everything up themselves.
SHELL := /bin/bash
UV_VERSION := 0.13.14
UV := $(shell command -v uv 2>/dev/null || echo $(HOME)/.local/bin/uv)
PY := .venv/bin/python
export UV_LINK_MODE := copy
# torch is the CPU wheel that lies on this kind of machine's disk (PyPI's default is a ~3 GB CUDA
# build): uv looks for wheels where the machine's pip does (PIP_FIND_LINKS, or pip's find-links).
ifndef UV_FIND_LINKS
UV_FIND_LINKS := $(or $(PIP_FIND_LINKS),$(shell python3 -m pip config get global.find-links 2>/dev/null))
endif
ifneq ($(UV_FIND_LINKS),)
export UV_FIND_LINKS
endif

.PHONY: run test bench setup setup-python lock setup-frontend setup-system lint typecheck imports pytest reproduce calibration clean

setup: setup-python setup-frontend

# uv from PyPI, then the locked environment with every extra (service, live, ray; torch is the
# CPU wheel on this machine's disk), compiled to bytecode: with PYTHONDONTWRITEBYTECODE=1 (set
# here and in the Dockerfile) Python would otherwise recompile torch, numba and scipy from source at every start (seconds each;
# once compiled, a later sync takes ~3 s).
setup-python:
	@command -v uv >/dev/null 2>&1 || python3 -m pip install --quiet "uv==$(UV_VERSION)"
	uv sync --frozen --quiet --compile-bytecode --all-extras

# uv.lock again after a change of pyproject.toml's dependencies (with the find-links above, so that
# torch stays the CPU build).
lock:
	uv lock

# The dashboard: Node packages from package-lock.json (again whenever the lock is newer than the
# installed tree) and the built assets FastAPI serves at /.
setup-frontend:
	@if [ -f frontend/package.json ]; then \
	  cd frontend && { [ node_modules/.package-lock.json -nt package-lock.json ] || npm ci --no-audit --no-fund --loglevel=error; } && npm run --silent build; \
	fi

# What the browser and database tests need from Debian: Chromium (no browser downloads here)
# and a running PostgreSQL server.
setup-system:
	@bash scripts/setup-system.sh

# The demo experiment, plus the committed reproduction results (if any) as finished experiments.
run: setup
	.venv/bin/alec serve --demo $(foreach d,$(wildcard results/gadanho2003*-*),--import $(d))

# docs/calibration.md's tables (docs/calibration.md says how): `make calibration STUDY=<name>`
# reruns one study file at full size on one core under nice and rewrites the tables,
# STUDY=all every study file; without STUDY the tables are rewritten from the committed results.
calibration:
	nice -n 19 .venv/bin/alec calibration $(if $(filter all,$(STUDY)),--all,$(STUDY))

lint:
	.venv/bin/ruff check .
	.venv/bin/ruff format --check .

typecheck:
	.venv/bin/mypy

imports:
	.venv/bin/lint-imports

pytest:
	$(PY) -m pytest -q

test: setup setup-system lint typecheck imports pytest

bench: setup
	.venv/bin/alec bench --targets
	$(PY) -m lab.bench_stats
	@if [ -f scripts/bench_api.py ]; then $(PY) scripts/bench_api.py; fi
	$(PY) scripts/bench_startup.py
	.venv/bin/alec bench --protocol

# The paper's Tables 3-5 and Figures 6-11 in the frozen reproduction world (gadanho2003v3, issue 20;
# the first reproduction, in gadanho2003, stays committed as results/gadanho2003-20x3000000).
# Resumable: finished chunks are skipped. The default is the paper's protocol, 100 trials of
# 3,000,000 steps of every controller (about 35 min to 1 h 15 min on 2 cores, `alec bench --protocol`
# estimates it for this machine; docs/reproduction.md says what the committed run took).
REPRO_TRIALS ?= 100
REPRO_STEPS ?= 3000000
REPRO_JOBS ?= 2
REPRO_WORLD ?= gadanho2003v3
REPRO_DIR ?= results/$(REPRO_WORLD)-$(REPRO_TRIALS)x$(REPRO_STEPS)
# Trials per chunk, the unit that is resumed and the batch one process runs: 100 for the paper's
# 100 trials, as a batch of 100 runs more trial-steps per CPU second (`alec bench --protocol`:
# 2 h 21 min on 2 processes, against 3 h 51 min with chunks of 20; lab/bench_protocol.py's
# PROTOCOL_CHUNK), 20 otherwise (part files are named by chunk).
REPRO_CHUNK ?= $(if $(filter 100,$(REPRO_TRIALS)),100,20)
REPRO := .venv/bin/alec reproduce --world $(REPRO_WORLD) --out $(REPRO_DIR) --trials $(REPRO_TRIALS) --steps $(REPRO_STEPS) --chunk $(REPRO_CHUNK)

reproduce: setup
	$(REPRO) --jobs $(REPRO_JOBS)
	.venv/bin/alec report $$($(REPRO) --list) --out docs --name reproduction.md \
	  --figures reproduction-figures --title "Reproduction of Gadanho (2003)" \
	  --notes docs/reproduction-notes.md

clean:
	rm -rf .venv frontend/node_modules frontend/dist .mypy_cache .ruff_cache .pytest_cache
