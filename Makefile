# make bench: set up if needed, then run the default run-bench suite.
# make test:  set up if needed, then run the whole test suite.
# make sweep: set up if needed, then run the example sweep (examples/sweeps/attenuation.toml):
#             its atlas is reports/sweep/attenuation/index.html.
# make docs:  set up if needed, then build the manual (mkdocs.yml, docs/) in strict mode into site/.
# make docs-tables: run the commands whose figures the manual gives; write docs/tables/*.md (minutes).
# make docs-images: render the manual's pictures of a report (docs/images/*.png) in headless Chromium.
# make docs-notebook: execute examples/notebooks/tour.ipynb and write its page, docs/notebook.md.
VENV ?= .venv
export VENV

.PHONY: bench test sweep docs docs-tables docs-images docs-notebook setup lint clean

bench: setup
	$(VENV)/bin/run-bench

test: setup
	$(VENV)/bin/python -m pytest

sweep: setup
	$(VENV)/bin/run-bench sweep examples/sweeps/attenuation.toml

docs: setup
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir site

docs-tables: setup
	$(VENV)/bin/python tools/docs-tables.py

docs-images: setup
	$(VENV)/bin/python tools/docs-images.py

docs-notebook: setup
	$(VENV)/bin/python tools/notebook-page.py

setup:
	@bash tools/setup.sh

lint: setup
	$(VENV)/bin/ruff check bench tests

clean:
	rm -rf $(VENV) site reports/*/ reports/index.html reports/results.json
