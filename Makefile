# The two commands of the README:
#   make reproduce   -- build .venv, install r50lib (runtime dependencies only), run the main
#                       job (python -m r50lib reproduce)
#   make test        -- build .venv, install r50lib with its test extra, run ruff, build the book
#                       (make book), then pytest (tests/, the browser test of the book included)
#                       and strict nbval (notebooks/) on both cores
# Both install the versions of requirements/lock.txt, the ones the stored outputs were made
# with. For development: make check (the fast subset, about 80 s). Also:
#   make book        -- the book as HTML (docs/_build/html/index.html) from the stored notebook
#                       outputs (nothing re-executed), warnings as errors, and its PDF
#                       (docs/_build/r50lib-book.pdf) where Chromium is installed
#   make test-oldest -- the whole suite and every notebook (outputs not compared) on the
#                       oldest versions pyproject.toml allows (requirements/oldest.txt), in .venv-oldest
#                       (the extra "suite": the test extra without slycot, which needs numpy >= 2)
#   make lock        -- regenerate requirements/lock.txt: the newest versions pyproject.toml allows
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
LOCK := requirements/lock.txt
OLDEST := requirements/oldest.txt
RUNTIME := $(VENV)/.installed-runtime
TESTING := $(VENV)/.installed-test
OLD := .venv-oldest
OLD_TESTING := $(OLD)/.installed-test
ARGS ?=
BOOK := docs/_build
SPHINX := $(BIN)/python -m sphinx -W --keep-going -q -d $(BOOK)/doctrees
# pytest-xdist: one worker per core; each notebook and each test module stays on one worker
# (its kernel, its module-scoped fixtures).
PYTEST := MPLBACKEND=Agg $(BIN)/python -m pytest -n 2 --dist loadscope
NBVAL := --nbval-current-env --nbval-sanitize-with notebooks/sanitize.cfg

.PHONY: install reproduce book test check lint test-oldest lock benchmarks clean

$(BIN)/python:
	$(PYTHON) -c 'import sys; assert sys.version_info >= (3, 11), "r50lib needs Python >= 3.11"'
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# the runtime dependencies only: what the main job needs
$(RUNTIME): pyproject.toml $(LOCK) | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e . -c $(LOCK)
	touch $(RUNTIME)

# everything else: tests, notebooks, dask, the QP solvers of the benchmarks
$(TESTING): pyproject.toml $(LOCK) $(RUNTIME)
	$(BIN)/python -m pip install --quiet -e ".[test]" -c $(LOCK)
	touch $(TESTING)

install: $(TESTING)

reproduce: $(RUNTIME)
	R50LIB_MAKE_COMMAND="make reproduce" $(BIN)/python -m r50lib reproduce $(ARGS)

lint: $(TESTING)
	$(BIN)/ruff check .

# -E: a fresh environment each time, so that a warning of an unchanged page is not skipped; the
# single-page build reuses it, and is printed to one PDF where Chromium exists.
book: $(TESTING)
	$(SPHINX) -E -b html docs $(BOOK)/html
	$(SPHINX) -b singlehtml docs $(BOOK)/singlehtml
	$(BIN)/python docs/print_pdf.py $(BOOK)

test: lint
	$(MAKE) --no-print-directory book
	$(PYTEST) --nbval $(NBVAL) tests notebooks $(ARGS)

check: lint
	$(PYTEST) -m "not slow" tests $(ARGS)

$(OLD_TESTING): pyproject.toml $(OLDEST)
	$(PYTHON) -m venv $(OLD)
	$(OLD)/bin/python -m pip install --quiet --upgrade pip
	$(OLD)/bin/python -m pip install --quiet -e ".[suite]" -c $(OLDEST)
	touch $(OLD_TESTING)

# Outputs are not compared (--nbval-lax): they were made with the locked versions, and older
# releases print some of them differently (sympy's line breaks, numpy's scalar repr).
test-oldest: $(OLD_TESTING)
	MPLBACKEND=Agg $(OLD)/bin/python -m pytest -n 2 --dist loadscope --nbval-lax $(NBVAL) tests notebooks $(ARGS)

lock:
	rm -rf .venv-lock
	$(PYTHON) -m venv .venv-lock
	.venv-lock/bin/python -m pip install --quiet --upgrade pip
	.venv-lock/bin/python -m pip install --quiet -e ".[test]"
	{ echo "# The versions the stored outputs were made with (Python 3.11, Linux): make lock"; \
	  .venv-lock/bin/python -m pip freeze --exclude-editable; } > $(LOCK)
	rm -rf .venv-lock

benchmarks: $(TESTING)
	status=0; for b in benchmarks/bench_*.py; do $(BIN)/python $$b || status=1; done; exit $$status

clean:
	rm -rf $(VENV) $(OLD) .pytest_cache .ruff_cache $(BOOK) docs/_generated docs/chapters docs/api
