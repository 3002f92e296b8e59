# Two commands: `make demo` runs the main job, `make test` runs the tests. Both build .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
DEMO ?= pipelines/ceiling_tile_lfd.toml
DEMO_OUT ?= runs/ceiling_tile_lfd
# Test workers (pytest-xdist): one per core; JOBS=0 runs in one process.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)

.PHONY: demo test lint venv bench clean screenshots

venv: $(STAMP)

# torch first, pinned: the CPU wheel on this machine's disk. An unpinned torch pulls CUDA.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev,ray]' torch==2.13.0
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/cbtools run $(DEMO) --out $(DEMO_OUT)

test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(JOBS)

# The rule set is pyproject.toml's [tool.ruff]; .ci/run runs this before the tests.
lint: $(STAMP)
	$(BIN)/ruff check cbtools tests benchmarks scripts

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_log.py

# Each study's recording in Rerun's web viewer (headless Chromium), as docs/screens/*.png.
screenshots: $(STAMP)
	$(BIN)/python scripts/screenshots.py

clean:
	rm -rf runs .pytest_cache
