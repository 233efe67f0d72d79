PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/glovebox up

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python -m benchmarks.planner
	$(BIN)/python -m benchmarks.runtime
	$(BIN)/python -m benchmarks.gui
	$(BIN)/python -m benchmarks.record
	$(BIN)/python -m benchmarks.hostile
	$(BIN)/python -m benchmarks.floor

clean:
	rm -rf $(VENV) out
