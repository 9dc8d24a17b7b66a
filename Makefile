# The two commands: `make demo` and `make test`. Each sets up .venv if it is missing.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all test-lowest lint typecheck bench agent figures docs clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/potnav demo --out-dir figures

# PYTEST_ARGS: more options (CI gives --durations=20). The compilation cache is kept in
# .pytest_cache/jax between runs (see conftest.py); `make clean` empties it.
test: $(STAMP)
	$(PY) -m pytest -m "not slow" -q -n 2 --dist loadfile $(PYTEST_ARGS)

# Lint and format (ruff; the rules are in pyproject.toml), then types (mypy).
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	PY=$(PY) .ci/typecheck

typecheck: $(STAMP)
	PY=$(PY) .ci/typecheck

# The lowest dependency versions pyproject.toml declares, in .venv-lowest: a smoke subset.
test-lowest:
	PYTHON=$(PYTHON) .ci/lowest

test-all: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadfile $(PYTEST_ARGS)

bench: $(STAMP)
	$(PY) benchmarks/fields.py
	$(PY) benchmarks/descent.py
	$(PY) benchmarks/env.py
	$(PY) benchmarks/planners.py
	$(PY) benchmarks/latency.py
	$(PY) -m benchmarks.timing
	$(PY) benchmarks/explore.py

# The documentation site (MkDocs Material, the API from the docstrings, the tutorial
# notebook) into site/; strict: a broken link or reference fails the build.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict --site-dir site

# The README's agent on u_trap: PPO on the JAX twin (about 4 minutes here), judged in Pymunk.
agent: $(STAMP)
	$(VENV)/bin/potnav train u_trap --out-dir figures/agent
	$(VENV)/bin/potnav evaluate figures/agent/policy.npz --episodes 200 --out-dir figures/agent

clean:
	rm -rf $(VENV) .venv-lowest .pytest_cache .hypothesis .mypy_cache .ruff_cache build site *.egg-info
