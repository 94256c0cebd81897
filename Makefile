# Two entry points: `make demo` (set up, run the two-agent crossing, write the figure) and
# `make test` (set up, run the test suite). Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MPLBACKEND := Agg

.PHONY: demo test bench lint mutate clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,paper-stack,ray,mujoco,runtime]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/riskmpc run scenarios/crossing.yaml --out runs/crossing

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/riskmpc bench --out runs/bench.json

# Mutation testing (not part of CI; hours of CPU): mutmut over sim/, control/, prediction/,
# constraints/ and agent.py ([tool.mutmut] in pyproject.toml); `mutmut browse` shows survivors.
mutate: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[mutate]"
	nice -n 19 $(BIN)/mutmut run
	$(BIN)/mutmut results

lint: $(STAMP)
	$(BIN)/ruff check src tests
	$(BIN)/ruff format --check src tests

clean:
	rm -rf $(VENV) runs mutants
