# make bench: set up if needed, then run the default run-bench suite.
# make test:  set up if needed, then run the whole test suite.
# make sweep: set up if needed, then run the example sweep (examples/sweeps/attenuation.toml):
#             its atlas is reports/sweep/attenuation/index.html.
VENV ?= .venv
export VENV

.PHONY: bench test sweep setup lint clean

bench: setup
	$(VENV)/bin/run-bench

test: setup
	$(VENV)/bin/python -m pytest

sweep: setup
	$(VENV)/bin/run-bench sweep examples/sweeps/attenuation.toml

setup:
	@bash tools/setup.sh

lint: setup
	$(VENV)/bin/ruff check bench tests

clean:
	rm -rf $(VENV) reports/*/ reports/index.html reports/results.json
