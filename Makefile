# Two commands on a fresh machine (Python 3.10-3.13, gcc, cmake; no ROS needed):
#   make run   - set up, then run the paper's circle experiment with PID and print a summary
#   make test  - set up, then run the test suite
SHELL := /bin/bash
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
ENV := source tools/env.sh &&
EXPERIMENT ?= config/experiments/circle_pid.yaml

.PHONY: setup run test test-hostile lint tune-pid experiments report docs bench soak clean \
	design-data design-data-check

setup:
	@bash tools/bootstrap.sh

run: setup
	@$(ENV) install/pos_experiment/lib/pos_experiment/run_experiment $(EXPERIMENT)

test: setup
	@$(ENV) python -m pytest

# The flood test ten times over (a stranger floods every topic of a real run; in make test
# once): for a machine under load, where a start-up race would show.
test-hostile: setup
	@for i in 1 2 3 4 5 6 7 8 9 10; do \
	  $(ENV) python -m pytest -q test/test_hostile.py -k floods || exit 1; done

# Every experiment file in config/experiments/, one after the other (about 6 minutes).
experiments: setup
	@$(ENV) status=0; for experiment in config/experiments/*.yaml; do \
	  echo "=== $$experiment"; \
	  install/pos_experiment/lib/pos_experiment/run_experiment --quiet $$experiment || status=1; \
	done; exit $$status

# The reproduction report (docs/results.md, docs/figures/): 55 runs through the nodes,
# PID and MVSTC, both hysteresis models, with and without noise, loaded stage (~45 min).
report: setup
	@$(ENV) install/pos_experiment/lib/pos_experiment/report --output docs --runs runs/report

# Speed, measured here and now (ping-pong, lockstep through the nodes, recorder, cores): name=value
# lines and a table. Not part of make test.
bench: setup
	@$(ENV) python tools/bench.py

# 60 s simulated (600,000 steps) through the nodes: peak memory of every process at 10 %,
# 50 % and the end (flat), messages lost (0), the run's numbers. Not part of make test.
soak: setup
	@$(ENV) python tools/soak.py

# The flexures' finite-element training and validation data and the mesh-convergence table
# (src/pos_design/data/, docs/design.md), regenerated in place; prints how far each file moved
# from the shipped one (about 12 minutes on the 2-core machine unshared, 40-60 under heavy
# load; docs/design.md). design-data-check regenerates
# into runs/design-data instead and fails if any entry moved by 0.1 % or more.
design-data: setup
	@$(ENV) python -m pos_design.design_data --data-dir src/pos_design/data

design-data-check: setup
	@$(ENV) python -m pos_design.design_data --data-dir src/pos_design/data \
	  --check runs/design-data

lint: setup
	@$(ENV) ruff check src test tools

# The architecture picture from its Graphviz source (Debian package graphviz).
docs:
	dot -Tsvg docs/architecture.dot -o docs/architecture.svg
	dot -Tpng -Gdpi=80 docs/architecture.dot -o docs/architecture.png

tune-pid: setup
	@$(ENV) python tools/tune_pid.py

clean:
	rm -rf build install log .venv
