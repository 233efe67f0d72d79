PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
#: Valkyrie's URDF and meshes (rtb-data, 116 MB): only for SCENE=valkyrie and the tests
VALKYRIE := $(VENV)/.valkyrie
SCENE ?= paper

.PHONY: run test lint bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

$(VALKYRIE): $(STAMP)
	$(BIN)/pip install -q -e '.[dev,valkyrie]'
	touch $(VALKYRIE)

run: $(STAMP) $(if $(filter valkyrie,$(SCENE)),$(VALKYRIE))
	$(BIN)/glovebox up --scene $(SCENE)

test: $(STAMP) $(VALKYRIE)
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
