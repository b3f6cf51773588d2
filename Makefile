# The two commands that do everything on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-all lint format bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[dev,fast,bench,dask,rl]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/evade compare --evaders poisson,random-walk --out out/demo --force

test: $(STAMP) lint
	$(BIN)/python -m pytest -q

test-all: $(STAMP) lint
	$(BIN)/python -m pytest -q -m ''

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks examples
	$(BIN)/ruff format --check src tests benchmarks examples
	$(BIN)/lint-imports

format: $(STAMP)
	$(BIN)/ruff format src tests benchmarks examples
	$(BIN)/ruff check --fix src tests benchmarks examples

clean:
	rm -rf $(VENV) out build src/*.egg-info

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_field.py --write docs/performance.md
	$(BIN)/python benchmarks/bench_field.py --dim 3 --write docs/performance3d.md
	$(BIN)/python benchmarks/bench_envs.py --write docs/rl_performance.md
