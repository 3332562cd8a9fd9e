# utm-toolkit: `make demo` and `make test` do everything, creating .venv on first use.
# Developer loop: `make test-fast` (no slow or browser tests) while working, `make lint`
# (ruff + mypy), then `make test` (everything) before pushing; `make docs` builds the
# documentation. .ci/run does lint, test, docs and the release check.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PLUGINS := $(wildcard plugins/*/pyproject.toml)

.PHONY: install demo test test-fast corpus bench lint lock system-deps docs release-check clean

# Every version comes from constraints.txt (`make lock` regenerates it), so a fresh clone
# installs what was tested.
$(STAMP): pyproject.toml constraints.txt $(PLUGINS) scripts/install-system-deps.sh
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q -c constraints.txt --upgrade pip setuptools wheel
	$(BIN)/python -m pip install -q -c constraints.txt -e '.[dev]'
	@for p in $(dir $(PLUGINS)); do $(BIN)/python -m pip install -q -c constraints.txt -e $$p || exit 1; done
	@touch $(STAMP)

install: $(STAMP)

# Debian packages the browser tests need (chromium); a no-op when already present.
system-deps:
	@bash scripts/install-system-deps.sh

demo: install
	$(BIN)/python -m utm_toolkit.demo

test: install system-deps
	$(BIN)/python -m pytest -n 2 --dist loadfile

# Markers (pyproject [tool.pytest.ini_options]): slow = over ~5 s, browser = headless Chromium.
test-fast: install
	$(BIN)/python -m pytest -n 2 --dist loadfile -m "not slow and not browser"

# Issue 15's whole corpus of hostile invocations (make test runs a quarter of it).
corpus: install
	UTM_CORPUS=full $(BIN)/python -m pytest tests/reliability -q

bench: install
	$(BIN)/python -m benchmarks

# The documentation: every tutorial's code run (its figures and screenshots made), the
# docstring examples run as doctests, then the API reference and the pages built by Sphinx
# with warnings as errors (and a public name without a docstring is one). Open
# docs/_build/html/index.html. TUTORIALS_PY=PY runs the tutorials with another install's
# interpreter (CI: the release check's fresh venv of the wheel).
TUTORIALS_PY ?= $(BIN)/python
docs: install
	$(BIN)/python docs/run_tutorials.py --python $(TUTORIALS_PY)
	$(BIN)/python -m pytest -q -p no:cacheprovider --doctest-modules utm_toolkit
	$(BIN)/python -m sphinx -b html -W --keep-going -q docs docs/_build/html

# Build the sdist and wheel, install the wheel into a fresh venv outside the checkout and
# run the commands a new user would (scripts/release_check.sh).
release-check: install
	PY=$(PY) bash scripts/release_check.sh

lint: install
	$(BIN)/ruff check utm_toolkit tests benchmarks plugins docs
	$(BIN)/mypy utm_toolkit

# The newest releases the index serves today, written to constraints.txt (then make test lint).
lock:
	PY=$(PY) bash scripts/lock.sh

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache docs/_build docs/api docs/tutorials/_generated
