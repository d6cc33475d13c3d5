# Two commands on a fresh machine (each makes its own virtual environment):
#   make demo   the scripted baseline on the paper's scenario: Table 1 and the figures, in out/
#   make test   the test suite (then test-engines: the RLlib, TorchRL and BenchMARL routes'
#               tests, in a venv of their own)
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
SEEDS  ?= 5
OUT    ?= out

.PHONY: demo test test-engines bench lint clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

# One stamp per set of extras; re-installs when pyproject.toml changes.
$(VENV)/.demo-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[plot]"
	touch $@

$(VENV)/.test-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[plot,train,dev]"
	touch $@

# The engines of issue 14 (RLlib, TorchRL, BenchMARL) in a venv of their own: ray pins
# gymnasium, so they do not move the main test venv's packages.
ENGINES_VENV ?= .venv-engines
$(ENGINES_VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(ENGINES_VENV)
	$(ENGINES_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(ENGINES_VENV)/bin/python -m pip install --quiet -e ".[train,dev,rllib,torchrl]"
	touch $@

demo: $(VENV)/.demo-installed
	mkdir -p $(OUT)
	$(BIN)/swarm table1 --n-seeds $(SEEDS) --json $(OUT)/table1.json
	$(BIN)/swarm figures --out $(OUT)/figures

# The whole suite: the core, baselines and training in .venv, then the engines' tests in
# .venv-engines (test-engines). About 7 minutes on a fresh 2-core machine, installs included.
test: $(VENV)/.test-installed
	$(BIN)/python -m pytest -q
	$(MAKE) test-engines

test-engines: $(ENGINES_VENV)/.installed
	$(ENGINES_VENV)/bin/python -m pytest -q tests/test_engine_*.py

bench: $(VENV)/.demo-installed
	$(BIN)/swarm bench --json $(OUT)/bench.json

lint: $(VENV)/.test-installed
	$(BIN)/ruff check swarm_env baselines training tests

clean:
	rm -rf $(VENV) $(ENGINES_VENV) $(OUT) .pytest_cache
