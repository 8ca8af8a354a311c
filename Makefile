# heli-afsmc: `make demo` runs the main job, `make test` the tests. Both bootstrap .venv.
SHELL := /bin/bash
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# DDS never leaves this machine; each make invocation gets its own domain unless one is given
# (the formula of heli_common/ros/rosenv.py run_domain_id, on make's process id).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 90 + 10 )))
export MPLBACKEND ?= Agg

.PHONY: venv demo test lint bench bench-graph bench-realtime soak sweep study gains clean readme

venv: $(STAMP)

$(STAMP): requirements.txt pyproject.toml setup.py
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "Python 3.11 is required (ROS 2 Jazzy wheels are cp311)"'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements.txt
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
	@touch $@

# The studies write first: compare's comparison.md includes what it finds in its --out (and leads
# with the verdict of the front: here a small one, every law with switching gains (SMC, AFSMC,
# ISMC) x 7 scales x 8 plants, 168 flights). All of it goes
# into a fresh out/.paper.partial, which replaces out/paper only once complete (Ctrl-C or a
# failure leaves out/paper as it was).
demo: venv
	rm -rf out/.paper.partial out/.paper.old
	$(VENV)/bin/heli-afsmc study front --plants 8 --scales 0.03125 0.0625 0.125 0.25 0.5 1 2 --out out/.paper.partial
	$(VENV)/bin/heli-afsmc study actuators --out out/.paper.partial
	$(VENV)/bin/heli-afsmc study robustness --out out/.paper.partial
	$(VENV)/bin/heli-afsmc compare --engine graph --out out/.paper.partial
	if [ -d out/paper ]; then mv out/paper out/.paper.old; fi; mv out/.paper.partial out/paper; rm -rf out/.paper.old
	@cat out/paper/comparison.md

test: venv
	$(PY) -m ruff check .
	$(PY) -m pytest -q

soak: venv
	$(VENV)/bin/heli-afsmc fly --engine graph --controller afsmc --scenario config/scenarios/soak.yaml --out out/soak
	@$(PY) -c 'import json; m = json.load(open("out/soak/metrics.json")); print({k: m[k] for k in ("sim_time_s", "wall_time_s", "max_error_after_15s_m", "mae_after_15s_m", "diverged", "memory")})'

sweep: venv
	$(VENV)/bin/heli-afsmc sweep config/sweeps/robustness.yaml --out out/sweep
	@cat out/sweep/sweep.md

# The full front: every law with switching gains (SMC, AFSMC, ISMC; PID has none) at 9 scales of its
# switching gains (1/32 to 8) over 50 plants, 1350 flights.
study: venv
	$(VENV)/bin/heli-afsmc study front --out out/study
	@cat out/study/front.md

# Both write out/bench/ (BENCHMARKS.md, bench.json; bench-graph: BENCHMARKS-graph.md): the tracked BENCHMARKS.md
# changes only when its new text is copied over. bench-graph is the guard alone: the in-process graph
# against the floor, where its tick goes, the processes engine in lockstep, and the run before.
bench: venv
	$(PY) -m benchmarks.bench

bench-graph: venv
	$(PY) -m benchmarks.bench --graph

# The pace-1.0 rows and their floor alone (about 15 min): out/bench/BENCHMARKS-realtime.md.
bench-realtime: venv
	$(PY) -m benchmarks.bench --realtime

lint: venv
	$(PY) -m ruff check .

# The switching-gain design over the design class, every law with switching gains (the README's gain table).
gains: venv
	$(VENV)/bin/heli-afsmc bounds --design --json out/gains/bounds.json

# After make demo, sweep, bench, gains or study: copy the outputs the README cites from each of their
# directories that exists into docs/results and regenerate its sections (out/bench only with make bench's
# bench.json: make bench-graph and bench-realtime write their own files there, which the README does not cite).
readme: venv
	$(PY) -m heli_afsmc.readme_tables --update $(foreach d,$(wildcard out/paper out/sweep out/gains out/study) $(if $(wildcard out/bench/bench.json),out/bench),--from $(d))

clean:
	rm -rf out build install log .pytest_cache
