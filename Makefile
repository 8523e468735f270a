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

# One worker per core (at most 4), whole files to a worker so module fixtures (a campaign, a recording) run once.
test: check
	$(BIN)/pytest -q -n auto --maxprocesses 4 --dist loadfile

# Re-record tests/golden/*.mcap after an intended change of behaviour (README: "Golden recordings").
golden: install
	$(BIN)/python scripts/golden.py

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache
