# The two README commands; both bootstrap .venv on a fresh machine with Python 3.11.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: demo test test-slow gradcheck bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# torch first, pinned to the CPU wheel that lies on this machine's disk
$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet torch==2.13.0
	$(BIN)/pip install --quiet -e .
	touch $@

$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

# until the evaluation harness exists: the physics demo plus one navigation episode
demo: $(STAMP)
	$(BIN)/grlsnam demo --out results/demo
	$(BIN)/grlsnam navigate --generator gates --seed 100010 --out results/navigate
	@echo "results: results/demo/{rollout,trace}.png, results/navigate/{episode.json,rollout.png,trace.png}"

test: $(TEST_STAMP)
	$(BIN)/python -m pytest -q

test-slow: $(TEST_STAMP)
	$(BIN)/python -m pytest -q -m slow

gradcheck: $(STAMP)
	$(BIN)/grlsnam gradcheck

bench: $(STAMP)
	$(BIN)/grlsnam bench kernels

clean:
	rm -rf $(VENV) results build *.egg-info
