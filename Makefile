# The two commands of the README: `make run` and `make test`. Both create the
# virtual environment first if it is missing or older than pyproject.toml.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: venv test test-fast lint run bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

lint: venv
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/lint-imports

# the test files in parallel, one worker per core (at most 4: each loads numpy, OpenCV and zenoh); a file's tests stay
# in one worker, so its module fixtures (an explored model, a daemon) are built once
PYTEST := $(BIN)/python -m pytest -q -n auto --maxprocesses 4 --dist loadfile

test: lint
	$(PYTEST)

test-fast: lint  ## skips the long explorations (marked slow); CI runs them all
	$(PYTEST) -m "not slow"

run: venv
	$(BIN)/robotd run --status

bench: venv
	$(BIN)/python bench/serial_loop.py
	$(BIN)/python bench/sim.py
	$(BIN)/python bench/model.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .hypothesis
