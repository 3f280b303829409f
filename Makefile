# ag2jax: `make test` and `make train TASK=pull_drawer` set everything up on a fresh clone.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
TASK   ?= pull_drawer
CAMERA ?= front
SEED   ?= 0
# PROFILE empty: train picks gpu when JAX sees a GPU, else cpu; pretrain uses gpu
PROFILE ?=
# pytest workers: test files are spread over them (CI has 2 cores; compiles are single-threaded)
TEST_WORKERS ?= 2
# Persistent XLA compilation cache shared by tests, training and benchmarks.
export JAX_COMPILATION_CACHE_DIR ?= $(CURDIR)/.cache/jax
export JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS ?= 0.5

.PHONY: install lint test train benchmark pretrain clean-cache

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

test: lint
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder tests

train: $(STAMP)
	$(PY) -m ag2jax train --task $(TASK) --camera $(CAMERA) --seed $(SEED) $(if $(PROFILE),--profile $(PROFILE))

pretrain: $(STAMP)
	$(PY) -m ag2jax pretrain --profile $(or $(PROFILE),gpu)

benchmark: $(STAMP)
	$(PY) benchmarks/run_all.py --out benchmarks/results/run_$(shell date +%Y-%m-%d)

clean-cache:
	rm -rf .cache/jax
