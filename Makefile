# The two commands that do everything on a fresh machine: `make demo` and `make test`
# (`make test` runs the linters, builds the documentation site strictly and runs the suite).
#
# Installs take their versions from the committed lock file (requirements/lock.txt): a fresh
# machine gets the versions CI passed with. `make lock` regenerates it deliberately;
# `make test-latest` installs the newest versions pyproject.toml allows, in a venv of its own,
# and runs the suite, which is how the next breakage upstream is found on purpose.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements/lock.txt
EXTRAS := dev,fast,bench,dask,rl,docs
LATEST := .venv-latest
# The trainer's venv (`make train-env`): the `train` extra brings PyTorch (several GB with its
# CUDA libraries on Linux), so it lives beside the default venv and `make test` never installs it.
TRAIN := .venv-train
TRAIN_STAMP := $(TRAIN)/.installed
# The suite runs on every core (pytest-xdist); the Numba kernels are compiled once, before the
# workers start, into a cache directory they all read (tests/conftest.py).
JOBS ?= auto
export NUMBA_CACHE_DIR ?= $(CURDIR)/$(VENV)/numba-cache
PYTEST_ARGS ?= -n $(JOBS) --durations=25

SITE := site

.PHONY: demo docs test test-all test-latest test-train train-env lint format bench fuzz lock clean

$(STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --constraint $(LOCK) -e '.[$(EXTRAS)]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/evade compare --evaders poisson-paper,random-walk --out out/demo --force

test: $(STAMP) lint docs
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

test-all: $(STAMP) lint docs
	$(BIN)/python -m pytest -q $(PYTEST_ARGS) -m ''

# Many more random bad inputs than the suite tries (tests/test_fuzz.py, FUZZ_EXAMPLES each).
fuzz: $(STAMP)
	FUZZ_EXAMPLES=$${FUZZ_EXAMPLES:-2000} $(BIN)/python -m pytest -q -n $(JOBS) tests/test_fuzz.py

test-latest:
	$(PYTHON) -m venv $(LATEST)
	$(LATEST)/bin/pip install --quiet --upgrade --upgrade-strategy eager -e '.[$(EXTRAS)]'
	$(LATEST)/bin/pip freeze --exclude-editable > $(LATEST)/versions.txt
	NUMBA_CACHE_DIR=$(CURDIR)/$(LATEST)/numba-cache $(LATEST)/bin/python -m pytest -q $(PYTEST_ARGS)

# The venv that trains learned policies: everything `make test` has that the trainer needs, plus
# PyTorch and Stable-Baselines3, at the lock file's versions. `make test-train` runs the suites
# that only run there (the Stable-Baselines3 adapter, skipped in the default venv).
$(TRAIN_STAMP): pyproject.toml $(LOCK)
	$(PYTHON) -m venv $(TRAIN)
	$(TRAIN)/bin/pip install --quiet --constraint $(LOCK) -e '.[dev,fast,rl,train]'
	touch $(TRAIN_STAMP)

train-env: $(TRAIN_STAMP)

test-train: $(TRAIN_STAMP)
	NUMBA_CACHE_DIR=$(CURDIR)/$(TRAIN)/numba-cache $(TRAIN)/bin/python -m pytest -q tests/test_sb3.py

# Resolve every dependency of every extra to exact versions, for every platform and Python
# that pyproject.toml allows (uv's universal resolution), from the ranges in pyproject.toml.
lock: $(STAMP)
	$(BIN)/uv pip compile pyproject.toml --all-extras --universal --python-version 3.11 \
		--custom-compile-command "make lock" --quiet -o $(LOCK)

# The documentation site (mkdocs.yml): strict, so a broken link or anchor, a page missing from
# the navigation or a reference to a name that does not exist fails the build. The scenario
# format and the policies pages are written at build time from the code (docs/hooks/pages.py).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir $(SITE)

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples docs/hooks
	$(BIN)/ruff format --check src tests benchmarks examples docs/hooks
	$(BIN)/lint-imports

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks examples docs/hooks
	$(BIN)/ruff check --fix src tests benchmarks examples docs/hooks

clean:
	rm -rf $(VENV) $(LATEST) $(TRAIN) $(SITE) out build src/*.egg-info

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_field.py --write docs/performance.md
	$(BIN)/python benchmarks/bench_field.py --dim 3 --write docs/performance3d.md
	$(BIN)/python benchmarks/bench_envs.py --write docs/rl_performance.md
