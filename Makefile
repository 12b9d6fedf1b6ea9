# regdyn: everything runs inside the project's own virtual environment (.venv).
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: install generate test test-all bench lint figures docs clean

$(STAMP): pyproject.toml setup.py
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[derive,dev,identify,sweep,docs]'
	touch $(STAMP)

install: $(STAMP)

# Generate every shipped robot into generated/, or one: make generate ROBOT=path/to/spec.yaml
# (a spec or a URDF spec; OUT=folder for robots that are not shipped)
ROBOT ?= $(sort $(wildcard robots/*.yaml))
OUT   ?= generated
generate: $(STAMP)
	$(BIN)/regdyn generate $(ROBOT) --out $(OUT)

# Default suite: everything but the `slow` marker (CI runs this), one worker per core
# (pytest-xdist; a test file stays in one worker, so its module fixtures are built once; the
# build cache is safe under concurrent processes). PYTEST_JOBS=0 runs it in this process.
PYTEST_JOBS ?= auto
XDIST = $(if $(filter 0,$(PYTEST_JOBS)),,-n $(PYTEST_JOBS) --dist loadfile)
test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" $(XDIST) $(PYTEST_ARGS)

# Everything, including the slow 6-DOF derivations.
test-all: $(STAMP)
	$(BIN)/python -m pytest -q $(XDIST) $(PYTEST_ARGS)

bench: $(STAMP)
	$(BIN)/python -m bench.derive_bench
	$(BIN)/python -m bench.gen_bench
	$(BIN)/python -m bench.control_bench
	$(BIN)/python -m bench.impedance_bench
	$(BIN)/python -m bench.sim_bench
	$(BIN)/python -m bench.load_bench
	$(BIN)/python -m bench.identify_bench
	$(BIN)/python -m bench.growth_bench
	$(BIN)/python -m bench.sweep_bench
	$(BIN)/python -m bench.figures_bench

# The thesis's simulation figures (chapters 2-4) as PNG in figures/. The identification
# experiment (one process, no sweep) runs beside the others, on the core their serial parts
# leave idle; its table is printed after theirs, and either failing fails the target.
figures: $(STAMP)
	mkdir -p build
	MPLBACKEND=Agg $(BIN)/python -m experiments.identification > build/identification.out 2>&1 & \
	  ident=$$!; MPLBACKEND=Agg $(BIN)/python -m experiments.figures; rc=$$?; \
	  wait $$ident; rc_ident=$$?; cat build/identification.out; \
	  test $$rc -eq 0 && test $$rc_ident -eq 0

# The documentation site, strictly (a broken link or a warning fails), into build/site/.
# The docs extra is part of `make install`, so that CI's `make test` runs the strict build
# (tests/test_docs.py); an older .venv gets it here on first use.
docs: $(STAMP)
	$(BIN)/python -c "import mkdocs, mkdocstrings, material" 2>/dev/null || $(BIN)/python -m pip install --quiet -e '.[docs]'
	NO_MKDOCS_2_WARNING=1 $(BIN)/python -m mkdocs build --strict

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy derive runtime

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache *.egg-info
