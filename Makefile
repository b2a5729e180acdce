# Set-up-and-go targets. Each creates .venv (Python >= 3.10, 3.11 preferred) and installs what it needs.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   := .venv
BIN    := $(VENV)/bin
OUT    ?= out/demo

.PHONY: demo test lint bench dist clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[all,dev]'
	touch $@

## demo: set up, then run the main job (the simulated mission) headless into $(OUT)
demo: $(BIN)/.installed
	MUJOCO_GL=egl $(BIN)/lcfusion demo --headless --out $(OUT)

## test: set up, then run the linters, the type checker and the whole test suite, then build
## the sdist and wheel and try the wheel in a fresh virtual environment (tests/packaging)
test: $(BIN)/.installed
	$(BIN)/ruff check src tests bench examples
	$(BIN)/ruff format --check src tests bench examples
	$(BIN)/mypy
	MUJOCO_GL=egl $(BIN)/pytest
	MUJOCO_GL=egl $(BIN)/pytest -m wheel tests/packaging

lint: $(BIN)/.installed
	$(BIN)/ruff check src tests bench examples
	$(BIN)/mypy

bench: $(BIN)/.installed
	$(BIN)/python bench/run.py

## dist: build the sdist and the wheel into dist/
dist: $(BIN)/.installed
	$(BIN)/python -m build --outdir dist

clean:
	rm -rf $(VENV) out dist build .pytest_cache .mypy_cache .ruff_cache
