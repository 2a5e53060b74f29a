# werofi_cg: `make test` and `make demo` set everything up from scratch (Python 3.11, pip, gcc).
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
export PYTHONHASHSEED := 0

.PHONY: setup codegen build test test-all lint demo bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(STAMP)

setup: $(STAMP)

## codegen: derive with SymPy, write generated/, compile it
codegen: $(STAMP)
	$(BIN)/python -m codegen --out generated
	$(BIN)/python -m werofi_cg.build

## build: compile generated/ only (no SymPy)
build: $(STAMP)
	$(BIN)/python -m werofi_cg.build

lint: $(STAMP)
	$(BIN)/ruff check codegen src tests bench examples
	$(BIN)/ruff format --check codegen src tests bench examples

# Both cores (pytest-xdist; by module, so a module-scoped fixture is built once); the tests marked slow (over about 20 s each) only in test-all, which CI runs.
PYTEST := $(BIN)/python -m pytest -q -n 2 --dist loadscope --durations=10

test: build lint
	$(PYTEST) -m "not slow"

test-all: build lint
	$(PYTEST)

demo: build
	$(BIN)/python -m werofi_cg.demo --out out/demo

bench: build
	$(BIN)/python -m bench

clean:
	rm -rf build out
