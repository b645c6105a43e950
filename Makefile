# acc-harness: everything a fresh machine with python3.11 and make needs.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
PIP_VERSION := 26.3

.PHONY: venv test demo bench lock clean

venv: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip==$(PIP_VERSION)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $@

test: venv
	$(BIN)/ruff check .
	$(BIN)/pytest

demo: venv
	$(BIN)/acc-harness demo

bench: venv
	$(BIN)/python benchmarks/radar_angles.py
	$(BIN)/python benchmarks/radar_synth.py

lock:
	rm -rf /tmp/acc-harness-lock && $(PYTHON) -m venv /tmp/acc-harness-lock
	/tmp/acc-harness-lock/bin/pip install --quiet -e '.[test,bench]'
	/tmp/acc-harness-lock/bin/pip freeze --exclude-editable > constraints.txt

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
