# The two commands of the README: `make demo` and `make test`. Both need only python3.11 and make.
PYTHON ?= python3.11
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test quick lint docs bench figures compare clean wheel

$(BIN)/python:
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; install Python 3.11 or pass PYTHON=/path/to/python3.11"; exit 1; }
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# The C++ (the compiled loop and the law's step) is built by the install (hatch_build.py);
# rebuilt when it changes. The build runs in the venv itself, so that it is built against the
# pin it runs on: its build needs go in first.
LOOP := coop_pin/_compiled_loop.cpp
BUILD_NEEDS := "hatchling>=1.18" "editables>=0.5" "setuptools>=68" "numpy>=1.26" "pin>=4.1" "cmeel-eigen>=3.4.1" "mujoco>=3.2"
$(STAMP): pyproject.toml hatch_build.py $(LOOP) | $(BIN)/python
	$(BIN)/python -m pip install --quiet $(BUILD_NEEDS)
	COOP_PIN_REQUIRE_KERNEL=1 $(BIN)/python -m pip install --quiet --no-build-isolation -e ".[test,lint,docs]"
	$(BIN)/python -m compileall -q coop_pin  # bytecode, as a wheel's install writes it
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/coop-pin demo

# Everything CI runs: lint, the docs (strict), every test (the plumbing too), and the core's tests
# again on the pure-Python forms of the compiled kernels.
test: $(STAMP) lint docs
	$(BIN)/python -m pytest -q -m "plumbing or not plumbing"
	COOP_PIN_PURE_PYTHON=1 $(BIN)/python -m pytest -q $(PURE_PYTHON_TESTS)

# The core's tests that the pure-Python forms must pass too (no compiler at install: the fallback)
PURE_PYTHON_TESTS := $(addprefix tests/test_,$(addsuffix .py,control hardware_contract \
	controller_contract sampled_law sampled_loop plant regressor paper_model sensors log plan \
	plan_knots margin mujoco_plant))

# The mathematics and physics only (`pytest` alone): under 5 minutes on 2 cores.
quick: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy coop_pin
	$(BIN)/lint-imports

# The documentation site (mkdocs.yml) into site/; a warning fails the build.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir site

# Prints its tables, writes benchmarks/results.json and the docs' page docs/benchmarks/latest.md,
# and draws that run's work-precision diagram (docs/work_precision.png).
bench: $(STAMP)
	$(BIN)/python benchmarks/run.py
	$(BIN)/python benchmarks/work_precision.py --redraw --json benchmarks/results.json

# A binary wheel (the compiled loop in it) in dist/, for machines without a C++ compiler: it runs
# compiled where the same pin (and mujoco) versions are installed, and says so otherwise.
wheel: $(STAMP)
	COOP_PIN_REQUIRE_KERNEL=1 $(BIN)/python -m pip wheel --no-deps --no-build-isolation -q -w dist .

clean:
	rm -rf $(VENV) build dist site *.egg-info .pytest_cache .mypy_cache .ruff_cache
	rm -f $(LOOP:.cpp=.*.so)

# The pictures in the README: the paper run's figures, regenerated.
figures: $(STAMP)
	$(BIN)/coop-pin run paper --out runs/paper --quiet
	cp runs/paper/fig1_object.png runs/paper/fig2_force.png runs/paper/fig3_residual_s.png runs/paper/fig4_torque.png docs/
	$(BIN)/coop-pin play runs/paper --html runs/paper.html
	chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader --hide-scrollbars \
	  --disable-background-networking --disable-component-update --disable-sync --no-first-run \
	  --user-data-dir=$$(mktemp -d) --window-size=1280,720 --virtual-time-budget=3000 \
	  --screenshot=$(CURDIR)/docs/playback.png file://$(CURDIR)/runs/paper.html
	$(BIN)/coop-pin run panda_pair --duration 8 --out runs/panda_pair --quiet --html runs/panda_pair.html
	chromium --headless --no-sandbox --disable-gpu --enable-unsafe-swiftshader --hide-scrollbars \
	  --disable-background-networking --disable-component-update --disable-sync --no-first-run \
	  --user-data-dir=$$(mktemp -d) --window-size=1280,720 --virtual-time-budget=3000 \
	  --screenshot=$(CURDIR)/docs/panda_playback.png file://$(CURDIR)/runs/panda_pair.html

# The README's table: the paper's law against its baselines.
compare: $(STAMP)
	$(BIN)/coop-pin compare paper
