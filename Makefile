# The two README commands; both bootstrap .venv on a fresh machine with Python 3.11.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test

.PHONY: demo physics-demo test test-slow gradcheck bench clean browser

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

# report.html's tests open the page in Debian's headless chromium: installed here when missing (as
# root, from Debian's packages; its chatter to the install log); without it those tests skip, saying so
browser:
	@command -v chromium > /dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get > /dev/null 2>&1 && \
	  echo "installing chromium (Debian) for the report.html browser tests" && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >> $(VENV)/install.log 2>&1; } || \
	  echo "chromium is not installed: the report.html browser tests will skip"

# both cores: pytest-xdist runs the tests in two processes (the suite takes about 7 minutes here)
test: $(TEST_STAMP) browser
	$(BIN)/python -m pytest -q -n 2

test-slow: $(TEST_STAMP)
	$(BIN)/python -m pytest -q -n 2 -m slow

gradcheck: $(STAMP)
	$(BIN)/grlsnam gradcheck

bench: $(STAMP)
	$(BIN)/grlsnam bench kernels

clean:
	rm -rf $(VENV) results build *.egg-info
