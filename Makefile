# thesis-rl: every command creates/refreshes .venv first, keyed on the dependency spec.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
SPEC_HASH := $(shell cat pyproject.toml requirements.lock | sha256sum | cut -c1-12)
STAMP := $(VENV)/.installed-$(SPEC_HASH)
BENCH_STAMP := $(VENV)/.bench-$(SPEC_HASH)
RAY_STAMP := $(VENV)/.ray-$(SPEC_HASH)
LAB_STAMP := $(VENV)/.lab-$(SPEC_HASH)
# pyproject.toml requires Python 3.11: checked before .venv is created or anything installed.
PYTHON_VERSION := 3.11
CHECK_PYTHON = v=$$($(PYTHON) -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null); \
  if [ "$$v" != "$(PYTHON_VERSION)" ]; then \
    echo "error: thesis-rl needs Python $(PYTHON_VERSION) (pyproject.toml: requires-python >=3.11,<3.12)," \
      "but PYTHON=$(PYTHON) is $${v:-not a working Python}." >&2; \
    echo "       Nothing was created. Point make at a $(PYTHON_VERSION) interpreter, e.g." \
      "'make test PYTHON=python$(PYTHON_VERSION)' or 'make test PYTHON=/path/to/python$(PYTHON_VERSION)'." >&2; \
    exit 1; fi
# nbmake skips any path containing "_build", so the converted chapters go elsewhere; they are
# passed to pytest as explicit files, so a chapter that is not collected is an error, not a skip.
NB_DIR := build/notebooks
CLAIMS_DIR := $(CURDIR)/build/claims
# Chapters are the MyST notebooks under book/ (plain pages carry no jupytext header).
CHAPTERS := $(shell grep -l "format_name: myst" book/*.md 2>/dev/null)

.PHONY: help venv lint test book check chromium bench clean check-python check-ray lab check-lab readme-figure records report

help:
	@echo "make book   - create .venv if needed and build the HTML book at THESIS_RL_SCALE (default: book)"
	@echo "make lint   - ruff over src, tests, benchmarks, tools and the chapters' code cells"
	@echo "make test   - make lint, then unit tests + every chapter executed with nbmake at smoke scale"
	@echo "make check  - build the book at smoke scale and check every page in headless Chromium (offline)"
	@echo "make bench  - benchmarks (ratios against peer implementations); BENCH_ARGS="ppo -- --quick" selects and passes flags"
	@echo "make clean  - remove build outputs (keeps .venv)"
	@echo "make check-ray - install the 'ray' extra and test thesis-rl sweep --backend ray on a local Ray instance"
	@echo "make lab    - install the 'lab' extra (JupyterLab + jupytext) and open the chapters book/*.md as notebooks;"
	@echo "              LAB_ARGS=--no-browser passes flags to jupyter lab (THESIS_RL_SCALE=smoke make lab: fast runs)"
	@echo "make check-lab - install the 'lab' extra; test a chapter opened and saved through JupyterLab, and run headless"
	@echo "make readme-figure - after make book: the README's picture of the preface's verdicts, from headless Chromium"
	@echo "make records - after make book at book scale: the moved chapters' claim records against their snapshot"
	@echo "make report - the replication report (_build/report/replication.html and .pdf) from the latest"
	@echo "              make book's claim records (builds the book first when there are none)"

venv: $(STAMP)

check-python:
	@$(CHECK_PYTHON)

$(STAMP): pyproject.toml requirements.lock
	@$(CHECK_PYTHON)
	@echo ">> creating $(VENV) for dependency spec $(SPEC_HASH)"
	rm -rf $(VENV)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c requirements.lock -e ".[dev]"
	touch $@

$(RAY_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -c requirements.lock -e ".[dev,ray]"
	touch $@

# The Ray backend of thesis-rl sweep on a local Ray instance: same results as the local backend.
check-ray: $(RAY_STAMP)
	THESIS_RL_TEST_RAY=1 $(BIN)/python -m pytest -q tests/test_sweep_ray.py -p no:cacheprovider

# The student's path: JupyterLab (the 'lab' extra) in .venv, serving book/. jupytext's contents
# manager opens the chapters (book/*.md) as notebooks and saves them back as .md; the settings
# override, in .venv only, makes that what a double click does (Open With -> Editor edits the text).
LAB_OVERRIDES := $(VENV)/share/jupyter/lab/settings/overrides.json
$(LAB_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -c requirements.lock -e ".[dev,lab]"
	mkdir -p $(dir $(LAB_OVERRIDES))
	echo '{"@jupyterlab/docmanager-extension:plugin": {"defaultViewers":' \
	  '{"markdown": "Jupytext Notebook", "myst": "Jupytext Notebook"}}}' > $(LAB_OVERRIDES)
	touch $@

# A kernel started from a chapter runs in book/ and sees THESIS_RL_SCALE (default: book). As root
# (a container), jupyter refuses to start without --allow-root, so it is passed there.
lab: $(LAB_STAMP)
	$(BIN)/jupyter lab $(if $(filter 0,$(shell id -u)),--allow-root) $(LAB_ARGS) book/

# A chapter converted with jupytext runs headless with jupyter execute at smoke scale.
check-lab: $(LAB_STAMP)
	THESIS_RL_TEST_LAB=1 $(BIN)/python -m pytest -q tests/test_lab.py -p no:cacheprovider

$(BENCH_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -c requirements.lock -e ".[dev,bench]"
	touch $@

NOTEBOOKS := $(patsubst book/%.md,$(NB_DIR)/%.ipynb,$(CHAPTERS))
# the pages that read the claims every other chapter recorded: the scorecard and the preface
SCORECARD_NB := $(filter %scorecard.ipynb %preface.ipynb,$(NOTEBOOKS))
# pytest-xdist workers for make test (both cores); PYTEST_JOBS=0 runs everything in one process.
PYTEST_JOBS ?= 2

# make lint: ruff over the Python code (pyproject.toml's [tool.ruff]), then over the chapters'
# code cells. Each chapter's code cells (its markdown cells, prose, left out) are written with
# jupytext to a py:percent script in build/lint/, linted under the same rules except these, which
# notebook code cells use on purpose:
#   E402  imports in later cells, where the code that needs them starts (a cell is not a module top)
#   B018  a bare expression as a cell's last line: Jupyter displays its value (a table, a figure)
# Reported lines are those of build/lint/<chapter>.py; each cell there starts with "# %%".
LINT_DIR := build/lint
LINT_NOTEBOOK_IGNORE := E402,B018
# A chapter's code lines fit the book's text column at 1280 px (book/_ext/static/thesis_book.css).
CHAPTER_LINE_LENGTH := 76
define CODE_CELLS_PY
import pathlib, sys
import jupytext
out = pathlib.Path(sys.argv[1])
for src in sys.argv[2:]:
    nb = jupytext.read(src)
    nb.cells = [c for c in nb.cells if c.cell_type == "code"]
    jupytext.write(nb, out / (pathlib.Path(src).stem + ".py"), fmt="py:percent")
endef
export CODE_CELLS_PY

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks tools
	$(BIN)/ruff format --check src tests benchmarks tools
	rm -rf $(LINT_DIR) && mkdir -p $(LINT_DIR)
	$(BIN)/python -c "$$CODE_CELLS_PY" $(LINT_DIR) $(CHAPTERS)
	$(BIN)/ruff check --line-length $(CHAPTER_LINE_LENGTH) --extend-ignore $(LINT_NOTEBOOK_IGNORE) $(patsubst book/%.md,$(LINT_DIR)/%.py,$(CHAPTERS))
	$(BIN)/python -m tools.page_budget $(CHAPTERS)

test: $(STAMP) lint
	rm -rf $(NB_DIR) $(CLAIMS_DIR) && mkdir -p $(NB_DIR)
	for f in $(CHAPTERS); do $(BIN)/jupytext --quiet --to ipynb -o $(NB_DIR)/$$(basename $${f%.md}).ipynb $$f || exit 1; done
	THESIS_RL_SCALE=smoke THESIS_RL_CLAIMS_DIR=$(CLAIMS_DIR) \
	  $(BIN)/python -m pytest -n $(PYTEST_JOBS) --dist worksteal tests $(filter-out $(SCORECARD_NB),$(NOTEBOOKS)) \
	  --nbmake --nbmake-timeout=600 -p no:cacheprovider
	# the scorecard and the preface read the claims every other chapter recorded: they run after them
	THESIS_RL_SCALE=smoke THESIS_RL_CLAIMS_DIR=$(CLAIMS_DIR) \
	  $(BIN)/python -m pytest $(SCORECARD_NB) --nbmake --nbmake-timeout=600 -p no:cacheprovider
	# the pages whose plumbing moved into the library record what they recorded before the move
	$(BIN)/python -m tools.records_match tests/records/smoke $(CLAIMS_DIR)

# Incremental and cached (book/_ext/thesis_book.py keys the execution cache and the claim records on
# src/, data/, the dependency spec and the scale). A build that did not finish cleanly, or one at
# another scale, starts the Sphinx environment afresh, so warnings are never hidden by a cache.
BOOK_SCALE = $${THESIS_RL_SCALE:-book}
book: $(STAMP)
	@scale=$(BOOK_SCALE); if [ "$$(cat _build/.book-ok 2>/dev/null)" != "$$scale" ]; then \
	  echo ">> fresh Sphinx environment (last build failed, or was at another scale)"; \
	  rm -rf _build/html _build/.doctrees _build/jupyter_execute; fi; rm -f _build/.book-ok
	THESIS_RL_SCALE=$(BOOK_SCALE) $(BIN)/jupyter-book build . -W -n --keep-going
	@echo $(BOOK_SCALE) > _build/.book-ok
	@echo ">> open _build/html/index.html"

# After a book-scale build (make book): the moved pages' records against their book-scale snapshot
records:
	$(BIN)/python -m tools.records_match tests/records/book "$$(ls -td _build/claims/*/ | head -1)"

# The replication report from the latest book build's claim records (tools/report.py): HTML,
# then a PDF printed by the browser check's headless Chromium. With no records, make book first.
report: $(STAMP) chromium
	@if ! ls _build/claims/*/*.json >/dev/null 2>&1; then \
	  echo ">> no claim records yet: make book first"; $(MAKE) --no-print-directory book; fi
	$(BIN)/python -m tools.report build

# The built book in a real browser, offline: Debian's chromium + chromium-driver (apt-get, see .ci/run).
check: $(STAMP) chromium
	# the checkers themselves: each assertion must fail on a deliberately broken page or report
	$(BIN)/python -m pytest -q tests/test_bookcheck.py tests/test_report_check.py -p no:cacheprovider
	THESIS_RL_SCALE=smoke $(MAKE) --no-print-directory book
	$(BIN)/python tools/bookcheck.py _build/html --screenshots _build/screenshots --json _build/bookcheck.json
	# the replication report of that build: written, printed to PDF, its pages rendered and checked
	$(BIN)/python -m tools.report build
	$(BIN)/python -m tools.report check
	# thesis-rl sweep --backend ray on a local Ray instance gives the local backend's results
	$(MAKE) --no-print-directory check-ray
	# the student's path: make lab's extra installs, and a chapter opens and runs through it
	$(MAKE) --no-print-directory check-lab

# Debian's browser for make check, and poppler-utils (pdftoppm, pdftotext, pdfimages) for the
# report's PDF check: installed with apt-get when absent (as root, e.g. in CI)
chromium:
	@if ! [ -x /usr/bin/chromium ] || ! [ -x /usr/bin/chromedriver ] || ! [ -x /usr/bin/pdftoppm ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium chromium-driver poppler-utils; \
	  else echo "make check needs Debian's chromium, chromium-driver and poppler-utils:" \
	    "sudo apt-get install chromium chromium-driver poppler-utils"; exit 2; fi; fi

# The README's picture of the preface's "Does the thesis hold?", taken of the last make book (at book
# scale) in the browser check's headless Chromium, with its sidecar (tools/readme_figure.py).
readme-figure: $(STAMP) chromium
	$(BIN)/python tools/readme_figure.py
	# and the replication report's first page, of the same build (tools/report.py)
	$(BIN)/python -m tools.report build
	$(BIN)/python -m tools.report picture

bench: $(BENCH_STAMP)
	# the reference test that needs the benchmark-only peer (skipped by make test, where it is absent)
	$(BIN)/python -m pytest -q tests/test_ppo.py -k stable_baselines3 -p no:cacheprovider
	$(BIN)/python -m pytest -q tests/test_ppo_sb3.py -p no:cacheprovider
	MPLBACKEND=Agg $(BIN)/python benchmarks/run_all.py $(BENCH_ARGS)

clean:
	rm -rf _build build .pytest_cache
	find . -name __pycache__ -type d -prune -not -path "./$(VENV)/*" -exec rm -rf {} +
