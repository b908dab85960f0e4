# The two README commands; both bootstrap .venv on a fresh machine with Python 3.11.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: demo physics-demo test test-slow gradcheck bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	@$(BIN)/python -m pip install --quiet --upgrade pip > $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)

# torch first, pinned to the CPU wheel that lies on this machine's disk
# pip's and setuptools' chatter goes to $(VENV)/install.log, shown only if an install fails
$(STAMP): $(BIN)/python pyproject.toml
	@echo "installing grlsnam into $(VENV) (log: $(VENV)/install.log)"
	@$(BIN)/pip install --quiet torch==2.13.0 >> $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)
	@$(BIN)/pip install --quiet -e . >> $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)
	@touch $@

$(TEST_STAMP): $(STAMP)
	@$(BIN)/pip install --quiet -e '.[test]' >> $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)
	@touch $@

# the main job: every method on the default suite (test-id + test-ood), report under results/default
demo: $(STAMP)
	$(BIN)/grlsnam eval --suite default --out results/default
	@echo "report: results/default/report.md (tables summary.csv, figures results/default/fig*.png)"

physics-demo: $(STAMP)
	$(BIN)/grlsnam demo --out results/demo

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
