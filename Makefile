# Two entry points for a fresh machine; each builds its own virtual environment.
#   make run   install and run the main job: one H-GRAIL run on the default scenario, with a summary
#   make test  install with the test extras and run the test suite
PYTHON ?= python3
RUN_VENV := .venv-run
TEST_VENV := .venv-test
OUT ?= runs/hgrail-seed0

.PHONY: run test lint clean

$(RUN_VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(RUN_VENV)
	$(RUN_VENV)/bin/pip install --quiet --upgrade pip
	$(RUN_VENV)/bin/pip install --quiet ".[images,report]"
	touch $@

$(TEST_VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(TEST_VENV)
	$(TEST_VENV)/bin/pip install --quiet --upgrade pip
	$(TEST_VENV)/bin/pip install --quiet -e ".[dev]"
	touch $@

run: $(RUN_VENV)/.installed
	$(RUN_VENV)/bin/hgrail run --scenario rldm2025-tabletop --system hgrail --seed 0 --out $(OUT) --overwrite

test: $(TEST_VENV)/.installed
	$(TEST_VENV)/bin/python -m pytest

lint: $(TEST_VENV)/.installed
	$(TEST_VENV)/bin/ruff check src tests benchmarks

clean:
	rm -rf $(RUN_VENV) $(TEST_VENV) runs
