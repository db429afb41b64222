# omr_freq: every target builds the virtual environment from pyproject.toml if needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: venv test report notebooks lint bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest --nbmake tests notebooks

lint: $(STAMP)
	$(BIN)/ruff check omr_freq tests notebooks benchmarks
	$(BIN)/ruff format --check omr_freq tests benchmarks

report: $(STAMP)
	$(BIN)/omr-freq report --out reports/omr_freq_report.pdf

# Every notebook executed headless, rendered to HTML with its figures (outputs are not committed).
notebooks: $(STAMP)
	$(BIN)/jupyter nbconvert --to html --execute --ExecutePreprocessor.timeout=900 \
		--output-dir reports/notebooks notebooks/*.ipynb

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

clean:
	rm -rf $(VENV) reports/*.pdf reports/*.json reports/notebooks .pytest_cache
