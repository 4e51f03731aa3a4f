# Two commands on a fresh machine (Python 3.10-3.13, gcc, cmake; no ROS needed):
#   make run   - set up, then run the paper's circle experiment with PID and print a summary
#   make test  - set up, then run the test suite
SHELL := /bin/bash
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
ENV := source tools/env.sh &&
EXPERIMENT ?= config/experiments/circle_pid.yaml

.PHONY: setup run test test-ros-free test-perturbed test-long numbers test-hostile lint tune-pid delay-margins \
	experiments report docs bench bench-live bench-realtime delay-trade-offs soak clean design-data \
	design-data-check design design-sensitivity

setup:
	@bash tools/bootstrap.sh

run: setup
	@$(ENV) install/pos_experiment/lib/pos_experiment/run_experiment $(EXPERIMENT)

# The ROS-free tier on both cores, then the node tests two files at a time (a lockstep run
# keeps about one core busy: its plant and controller take turns), each worker in a DDS
# domain of its own; both tiers run, and either failing fails.
test: setup
	@$(ENV) status=0; \
	python -m pytest -q -m "not nodes and not long" -n 2 --dist worksteal || status=1; \
	python -m pytest -q -m "nodes and not long" -n 2 --dist loadfile || status=1; \
	exit $$status

# The ROS-free tier (no node process): under a minute.
test-ros-free: setup
	@$(ENV) python -m pytest -q -m "not nodes and not long" -n 2 --dist worksteal

# The ROS-free tier with the loop's starting numbers perturbed in their last bits, as another
# CPU's libraries would round them (pos_stage_model.perturbation): no test may depend on
# them. CI runs it after make test.
test-perturbed: setup
	@$(ENV) POS_PERTURB_LAST_BITS=1e-12 python -m pytest -q -m "not nodes and not long" -n 2 --dist worksteal

# What make test leaves out for time (not run by CI): the tests marked long.
test-long: setup
	@$(ENV) python -m pytest -q -m long

# The shipped experiments' figures, ROS-free; with BASE=<commit>, compared figure by figure
# with that commit built beside this tree on this machine (tools/experiment_figures.py).
numbers: setup
	@$(ENV) python tools/experiment_figures.py $(if $(BASE),--base $(BASE))

# The flood test ten times over (a stranger floods every topic of a real run; in make test
# once): for a machine under load, where a start-up race would show.
test-hostile: setup
	@for i in 1 2 3 4 5 6 7 8 9 10; do \
	  $(ENV) python -m pytest -q test/test_hostile.py -k floods || exit 1; done

# Every experiment file in config/experiments/ (17 files, 41 s simulated in all), one after
# the other (about 4 minutes).
experiments: setup
	@$(ENV) status=0; for experiment in config/experiments/*.yaml; do \
	  echo "=== $$experiment"; \
	  install/pos_experiment/lib/pos_experiment/run_experiment --quiet $$experiment || status=1; \
	done; exit $$status

# The reproduction report (docs/results.md, docs/figures/): 59 runs through the nodes (PID and
# MVSTC, both hysteresis models, with and without noise, the loaded stage, the paper's
# variants) and the ROS-free sweeps (about 14 minutes).
report: setup
	@$(ENV) install/pos_experiment/lib/pos_experiment/report --output docs --runs runs/report

# Speed, measured here and now (ping-pong, lockstep through the nodes, recorder, cores): name=value
# lines and a table, which it writes into docs/performance.md between its markers. Not part
# of make test. With BASE=<commit>, also the ROS-free core factors of that commit (built
# beside this tree, as make numbers BASE= does) and of this tree in paired rounds:
# core_rt_factor_<law>_vs_base lines.
bench: setup
	@$(ENV) python tools/bench.py $(if $(BASE),--base $(BASE))

# The live bridge's cost (issue 28): five paired rounds of the 4 s MVSTC circle without and
# with the bridge (started as a run's nodes.live entry) and a client subscribed to every
# channel (lockstep_ratio_mvstc_live_over_plain, goal >= 0.95 for the median round), then
# export_foxglove_s of the last run (goal <= 5 s). About 6 minutes.
bench-live: setup
	@$(ENV) python tools/bench_live.py

# The real-time figures through ROS (docs/realtime.md): rounds of 200,000 periods (20 s at
# 10 kHz) of the empty loop in the loop node's place, the loop node with MVSTC and the loop
# node on the remote stage, alternated, each with the trajectory node and the recorder; then
# the 4 s circle at pace max (rt_max_factor). name=value lines; about 6 minutes.
# ROUNDS=, PERIODS= override the 3 rounds of 200,000 periods.
bench-realtime: setup
	@$(ENV) python tools/bench_realtime.py --nodes $(if $(ROUNDS),--rounds $(ROUNDS)) \
		$(if $(PERIODS),--periods $(PERIODS))

# 60 s simulated (600,000 steps) through the nodes: peak memory of every process at 10 %,
# 50 % and the end (flat), messages lost (0), the run's numbers; then the property tests with
# thousands of fresh cases each (hypothesis profile explore; make test draws a fixed few
# hundred). Not part of make test.
soak: setup
	@$(ENV) python tools/soak.py
	@$(ENV) HYPOTHESIS_PROFILE=explore python -m pytest -q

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

# The structural design from the shipped data (docs/design.md, "Surrogate" onwards): the LS-SVR
# surrogates and their validation, the stage model at Table 2, the direct-FEA check (Table 2
# from the shipped studies, the optimum computed: ~1 min of the total), the PSO optimum and
# its DE check, the sensitivity; prints name=value lines, rewrites docs/design.md between its
# make-design markers, the figures (docs/figures/design_*.png) and the tilt model files of
# the co-design's designs with their index (config/design/); then the co-design study: each
# design under MVSTC, circle and step, unloaded and loaded, through sweep (runs/codesign),
# its table into docs/design.md. Under 2 minutes on the 2-core machine.
design: setup
	@$(ENV) python -m pos_design.design --docs docs/design.md --figures docs/figures \
	  --models config/design
	@rm -rf runs/codesign
	@$(ENV) python -m pos_simulation.codesign --designs config/design/designs.yaml \
	  --output runs/codesign --docs docs/design.md

# The sensitivity of the Table 2 figures to the parts' assumed dimensions (geometry.ASSUMED:
# stack section, output blocks; six RA FEA solutions at +-5 %, several minutes), written to
# its own marked section of docs/design.md.
design-sensitivity: setup
	@$(ENV) python -m pos_design.design --part-sensitivity --docs docs/design.md

lint: setup
	@$(ENV) ruff check src test tools

# The architecture pictures from their Graphviz sources (Debian package graphviz): the nodes
# and topics of a run, and the packages by layer.
docs:
	dot -Tsvg docs/architecture.dot -o docs/architecture.svg
	dot -Tpng -Gdpi=80 docs/architecture.dot -o docs/architecture.png
	dot -Tsvg docs/packages.dot -o docs/packages.svg
	dot -Tpng -Gdpi=80 docs/packages.dot -o docs/packages.png

tune-pid: setup
	@$(ENV) python tools/tune_pid.py $(if $(MODEL),--model $(MODEL))

# The shipped closed-loop experiments' delay margins (docs/latency.md; about ten seconds).
delay-margins: setup
	@$(ENV) python tools/delay_margins.py

# The PID's and MVSTC's delay margin against circle error, their knees and the figures of
# docs/latency.md; MVSTC adapting under a drive delay; the loop's I/O latency measured on
# this machine and the circle with it modelled (about six minutes).

delay-trade-offs: setup
	@$(ENV) python tools/delay_margins.py --pid --seeds 1 2 3 \
		--plot docs/figures/pid_delay_margin.png
	@$(ENV) python tools/delay_margins.py --rho 3 10 15 20 30 50 100 300 1000 \
		--plot docs/figures/mvstc_rho_delay_margin.png
	@$(ENV) python tools/delay_margins.py --adapting 0 20 40 60 80 100 120 140
	@$(ENV) python tools/delay_margins.py --measured --seconds 4

clean:
	rm -rf build install log .venv

# Sweeps on Dask (docs/sweeps.md). sweep-rho-frequency: MVSTC's rho (8 values) x the loaded
# stage's tilt-mode frequency (8 values, 60-120 Hz) x 20 seeds, 1,280 ROS-free runs of the 4 s
# circle on a local cluster of this machine's cores (config/sweeps/rho_loaded_frequency.yaml);
# the table and figures in runs/sweeps/rho_loaded_frequency/ (a re-run skips what is done),
# the heat map and the curves copied to docs/figures/. bench-sweep: the same 200 cases serially
# and on Dask in paired rounds (tools/bench_sweep.py; name=value lines).
.PHONY: sweep-rho-frequency bench-sweep
SWEEP_RHO := runs/sweeps/rho_loaded_frequency
sweep-rho-frequency: setup
	@$(ENV) sweep config/sweeps/rho_loaded_frequency.yaml --output $(SWEEP_RHO)
	@cp $(SWEEP_RHO)/figures/max_error_urad_heatmap.png docs/figures/sweep_rho_loaded_frequency_heatmap.png
	@cp $(SWEEP_RHO)/figures/max_error_urad_vs_controller_mvstc_rho.png docs/figures/sweep_rho_max_error.png
	@cp $(SWEEP_RHO)/figures/max_error_urad_vs_plant_loaded_frequency_hz.png docs/figures/sweep_loaded_frequency_max_error.png

bench-sweep: setup
	@$(ENV) python tools/bench_sweep.py
