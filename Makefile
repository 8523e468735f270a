# The two commands of the README: `make demo` runs the default mission, `make test` runs what CI runs.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: demo test check install clean golden

$(BIN)/arcus: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	@touch $(BIN)/arcus

install: $(BIN)/arcus

demo: install
	$(BIN)/arcus run

check: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

test: check
	$(BIN)/pytest -q

# Re-record tests/golden/*.mcap after an intended change of behaviour (README: "Golden recordings").
golden: install
	$(BIN)/python scripts/golden.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
