# Two entry points: `make demo` (set up, run the two-agent crossing, write the figure) and
# `make test` (set up, run the test suite). Both create .venv on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# ROS 1 (Debian's rospy, for the system interpreter) and the venv the ROS 1 bridge runs in.
ROS_STAMP := .venv-ros/.installed
export MPLBACKEND := Agg

.PHONY: demo test bench docs tables lint mutate clean ros1 ros1-if-root cc-if-root

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,paper-stack,ray,mujoco,runtime,ros2,docs,baselines]"
	touch $(STAMP)

demo: $(STAMP) cc-if-root
	$(BIN)/riskmpc run scenarios/crossing.yaml --out runs/crossing

test: $(STAMP) ros1-if-root cc-if-root
	$(BIN)/python -m pytest

# The model functions are compiled by the system's C compiler (riskmpc.dynamics.codegen); as
# root with apt-get, a machine without one gets Debian's gcc. Elsewhere they run interpreted,
# with a warning (and the tests that compare compiled with interpreted code fail).
cc-if-root:
	@if command -v "$${CC:-cc}" >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		apt-get update -qq && apt-get install -y --no-install-recommends gcc libc6-dev >/dev/null; \
	else \
		echo "cc: no C compiler; the model functions run interpreted (slower, same results)"; \
	fi

ros1: $(ROS_STAMP)

$(ROS_STAMP): pyproject.toml scripts/install-ros1.sh
	bash scripts/install-ros1.sh

# Installing ROS 1 needs root and apt-get (CI has both); elsewhere its tests skip and say why.
ros1-if-root:
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
		$(MAKE) --no-print-directory ros1; \
	else \
		echo "ros1: not root with apt-get, ROS 1 not installed; its tests skip without .venv-ros"; \
	fi

# The documentation site into site/ (open site/index.html); a warning fails it, as in CI.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

# Rewrite the tables of README.md and docs/ that come from docs/data (scripts/published_tables.py).
tables: $(STAMP)
	$(BIN)/python scripts/published_tables.py

bench: $(STAMP)
	$(BIN)/riskmpc bench --out runs/bench.json

# Mutation testing (not part of CI; hours of CPU): mutmut over sim/, control/, prediction/,
# constraints/ and agent.py ([tool.mutmut] in pyproject.toml); `mutmut browse` shows survivors.
mutate: $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[mutate]"
	nice -n 19 $(BIN)/mutmut run
	$(BIN)/mutmut results

lint: $(STAMP)
	$(BIN)/ruff check src tests scripts
	$(BIN)/ruff format --check src tests scripts

clean:
	rm -rf $(VENV) .venv-ros runs mutants site
