PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
#: Valkyrie's URDF and meshes (rtb-data, 116 MB): only for SCENE=valkyrie and the tests
VALKYRIE := $(VENV)/.valkyrie
SCENE ?= paper

.PHONY: run test check shuffled bench clean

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

#: the loop between edits (under a minute warm): no process, browser, Valkyrie or seconds-long test
check: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	$(BIN)/python -m pytest -q -m "not slow"

#: the whole suite in a shuffled order (SEED=n repeats one): no outcome may depend on the order
SEED ?= $(shell date +%s)
shuffled: $(STAMP) $(VALKYRIE)
	$(BIN)/python -m pytest -q -p random_order --random-order-bucket=module --random-order-seed=$(SEED)

bench: $(STAMP)
	$(BIN)/python -m benchmarks.planner
	$(BIN)/python -m benchmarks.runtime
	$(BIN)/python -m benchmarks.gui
	$(BIN)/python -m benchmarks.record
	$(BIN)/python -m benchmarks.hostile
	$(BIN)/python -m benchmarks.floor

clean:
	rm -rf $(VENV) out
