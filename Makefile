# make bench: set up if needed, then run the default run-bench suite.
# make test:  set up if needed, then run the whole test suite.
VENV ?= .venv
export VENV

.PHONY: bench test setup lint clean

bench: setup
	$(VENV)/bin/run-bench

test: setup
	$(VENV)/bin/python -m pytest

setup:
	@bash tools/setup.sh

lint: setup
	$(VENV)/bin/ruff check bench tests

clean:
	rm -rf $(VENV) reports/*/ reports/index.html reports/results.json
