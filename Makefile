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
# Persistent XLA compilation cache shared by tests, training and benchmarks, of every program
# however small (a run builds ~240, most under 0.5 s: a new process then compiles none of them).
export JAX_COMPILATION_CACHE_DIR ?= $(CURDIR)/.cache/jax
export JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS ?= 0

.PHONY: install lint test train benchmark pretrain human-venv clean-cache

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $(STAMP)

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

# human-venv: the own-videos test masks its clips with the real MediaPipe (tests/test_distributed.py)
test: lint human-venv
	$(PY) -m pytest -q -n $(TEST_WORKERS) --dist loadfile --no-loadscope-reorder tests

train: $(STAMP)
	$(PY) -m ag2jax train --task $(TASK) --camera $(CAMERA) --seed $(SEED) $(if $(PROFILE),--profile $(PROFILE))

# make pretrain DATA=DIR: your own videos. MediaPipe masks the hands and people (in .venv-human:
# mediapipe 0.10.21, the last release shipping its models, pins numpy<2, which JAX cannot use),
# written as mask videos to MASKS, then the agent is inpainted and the encoder pretrained.
DATA  ?=
MASKS ?= $(patsubst %/,%,$(DATA))-masks
HUMAN_VENV  := .venv-human
HUMAN_STAMP := $(HUMAN_VENV)/.installed

pretrain: $(STAMP)
ifeq ($(DATA),)
	$(PY) -m ag2jax pretrain --profile $(or $(PROFILE),gpu)
else
	$(MAKE) human-venv
	$(HUMAN_VENV)/bin/python -m ag2jax.data.mask_videos --videos $(DATA) --out $(MASKS)
	$(PY) -m ag2jax pretrain --profile $(or $(PROFILE),gpu) --data $(DATA) --masks $(MASKS)
endif

human-venv: $(HUMAN_STAMP)

# mediapipe's own requirements add jax 0.7, sentencepiece, sounddevice and opencv-contrib (1 GB);
# its hands and selfie-segmentation solutions import only the packages named here (0.4 GB).
$(HUMAN_STAMP): pyproject.toml
	$(PYTHON) -m venv $(HUMAN_VENV)
	$(HUMAN_VENV)/bin/pip install -q 'numpy<2' 'protobuf<5' absl-py attrs flatbuffers matplotlib \
	  'opencv-python-headless<4.12'
	$(HUMAN_VENV)/bin/pip install -q --no-deps 'mediapipe==0.10.21'
	$(HUMAN_VENV)/bin/pip install -q --no-deps -e .
	touch $(HUMAN_STAMP)

benchmark: $(STAMP)
	$(PY) benchmarks/run_all.py --out benchmarks/results/run_$(shell date +%Y-%m-%d)

clean-cache:
	rm -rf .cache/jax
