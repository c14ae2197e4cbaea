# Every target creates (once) and uses the virtual environment .venv at the repository root.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
PIP := $(BIN)/python -m pip
PYTEST_WORKERS ?= 2

.PHONY: venv test test-all reproduce reproduce-quick robustness report-invariant demo bench-env bench-eval bench-train baselines train-curves train-check scratch-check scratch-runs robust-runs stability-check ablation-reward ablation-grouping bench-vector test-clients test-viewer clean

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -c constraints.txt -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# The fast default run: every test but those marked slow (over about 10 s alone).
test: $(STAMP)
	$(BIN)/python -m pytest -n $(PYTEST_WORKERS) --dist loadgroup -m "not slow" tests

# Every test, the slow ones included (what CI runs), with the optional jaxmarl that tests/test_jaxmarl.py needs (make
# test skips those tests where it is not installed).
test-all: $(STAMP)
	$(PIP) install -q -c constraints.txt -e '.[dev,jaxmarl]'
	$(BIN)/python -m pytest -n $(PYTEST_WORKERS) --dist loadgroup tests

# The main job: Tables 3-5 and Figures 17-23 from the shipped checkpoints, ours beside the paper's -> results/REPORT.md.
reproduce: $(STAMP)
	$(BIN)/packhunt reproduce --out results

# A preview of the report in minutes: the whole report with 100 episodes a cell -> results-quick/REPORT.md.
reproduce-quick: $(STAMP)
	$(BIN)/packhunt reproduce --quick

# The shipped policies against sensing delay, noise and lost messages, 1000 episodes a cell
# -> results/ROBUSTNESS.md, robustness.json and a figure per factor; REPORT.md links it when it is there.
robustness: $(STAMP)
	$(BIN)/packhunt robustness --out results

# The report's invariant across two commits: every success_rate and ci95 of two report.json files (e.g. two clean clones' make reproduce)
# equal, keyed by table, policy, mode, seed index, groups and a_max: make report-invariant OLD=a/report.json NEW=b/report.json
# (NEW_KEYS=1: cells found in one file only, new seeds or rows, are listed apart; only a changed value fails)
report-invariant: $(STAMP)
	$(BIN)/python benchmarks/report_invariant.py $(if $(NEW_KEYS),--allow-new-keys) $(OLD) $(NEW)

# A swarm of 12 against the enemy at a_max 0.45 with the scripted heuristic (no training needed).
demo: $(STAMP)
	$(BIN)/packhunt simulate --scenario swarm --policy heuristic --enemy-accel 0.45 --seed 0 \
		--plot results/demo/trajectory.png --curves results/demo/curves.png \
		--animate results/demo/episode.gif --trajectory results/demo/trajectory.npz
	@echo "wrote results/demo/{trajectory.png,curves.png,episode.gif,trajectory.npz}"

bench-env: $(STAMP)
	$(PIP) install -q -c constraints.txt -e '.[dev,bench]'
	$(BIN)/python benchmarks/env_throughput.py

# The report's evaluation against the machine's limit: a row of Table 4 and of Table 5 (1000 episodes a cell) against a
# bare vmapped env-plus-actor step at the same lane count (docs/performance.md).
bench-eval: $(STAMP)
	$(BIN)/python benchmarks/eval_throughput.py --json docs/eval_throughput.json

# Every shipped preset, one seed against 4 in one program, the split of an update and its distance to the machine's
# limit, in about 10 min: fills the table of docs/performance.md.
bench-train: $(STAMP)
	$(BIN)/python benchmarks/train_throughput.py --write docs/performance.md

# Agent-steps/s of the PettingZoo wrapper against the batched Gymnasium env (256 worlds), group and swarm.
bench-vector: $(STAMP)
	$(BIN)/python benchmarks/vector_throughput.py

# Other learners (Stable-Baselines3, SuperSuit, RLlib) in their own .venv-clients; torch first, as the CPU build.
CLIENTS := .venv-clients
CLIENTS_STAMP := $(CLIENTS)/.installed
$(CLIENTS_STAMP): pyproject.toml constraints.txt requirements-clients.txt
	test -x $(CLIENTS)/bin/python || $(PYTHON) -m venv $(CLIENTS)
	$(CLIENTS)/bin/python -m pip install -q --upgrade pip
	$(CLIENTS)/bin/python -m pip install -q torch==2.13.0
	$(CLIENTS)/bin/python -m pip install -q -c constraints.txt -r requirements-clients.txt -e .
	touch $(CLIENTS_STAMP)

# tests/test_clients.py (it skips in .venv): SB3's VecEnv conventions, a short PPO, the README recipes, RLlib.
test-clients: $(CLIENTS_STAMP)
	$(CLIENTS)/bin/python -m pytest tests/test_clients.py

# The episode viewer (packhunt simulate/eval --html) in headless Chromium: Debian's chromium package, installed here
# where it can be (root with apt-get), driven by Playwright's Python API through its executable_path, so no browser
# is downloaded; tests/browser, which `make test` does not collect.
CHROMIUM ?= /usr/bin/chromium
test-viewer: $(STAMP)
	@test -x $(CHROMIUM) || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && \
		{ apt-get install -y -q chromium || { apt-get update -q && apt-get install -y -q chromium; }; }; } || true
	@test -x $(CHROMIUM) || { echo "make test-viewer: no $(CHROMIUM): install Debian's package chromium (apt-get install chromium)" >&2; exit 1; }
	$(PIP) install -q "playwright>=1.40,<2"
	PACKHUNT_BROWSER_TESTS=1 PACKHUNT_CHROMIUM=$(CHROMIUM) $(BIN)/python -m pytest tests/browser

# Eight minutes of training from scratch (no warm start) with the fast preset, and the curves (docs/training_curves.png).
TRAIN_MINUTES ?= 8
TRAIN_SPACES ?= bio
train-curves: $(STAMP)
	$(BIN)/python benchmarks/timed_training.py --minutes $(TRAIN_MINUTES) --spaces $(TRAIN_SPACES) --out runs/scratch \
		--plot docs/training_curves.png

# Acceptance: the fast preset from the code alone (warm start from the scripted teacher, then PPO) must reach 97%.
train-check: $(STAMP)
	$(BIN)/python benchmarks/train_check.py --out runs/train-check

# Acceptance of learning from scratch: one seed (SEED) of SPACE with the scratch preset, no teacher and no
# demonstrations anywhere, then 1000 fresh episodes a cell, sampled, the group and the swarm of 12 at every a_max of
# Tables 4 and 5: PASS or FAIL against the per-seed targets, with every cell's margin. FMA=off trains under another
# rounding (XLA's fused multiply-add off, as tests/conftest.py's rerun_without_fma).
SPACE ?= bio
SEED ?= 0
FMA ?= on
scratch-check: $(STAMP)
	$(BIN)/python benchmarks/scratch_check.py --space $(SPACE) --seed $(SEED) --fma $(FMA) \
		--json runs/scratch-check-$(SPACE)-s$(SEED)-fma$(FMA).json

# The shipped runs from scratch: seeds 0-4 of SPACE (bio or original), each its own resumable run of the scratch
# preset (runs/SPACE-scratch-sN), then stacked into checkpoints/SPACE-scratch with its COMMAND.md.
scratch-runs: $(STAMP)
	$(BIN)/python benchmarks/ship_scratch.py --space $(SPACE) --seeds 0,1,2,3,4

# The shipped robust policies (decision W12): seeds 0-2 of SPACE, each going on from the same seed of
# checkpoints/SPACE-scratch in the drawn worlds, deciding on its estimate (W14); stacked into checkpoints/SPACE-robust.
robust-runs: $(STAMP)
	$(BIN)/python benchmarks/ship_scratch.py --space $(SPACE) --seeds 0,1,2 --preset robust \
		--param warm_start.checkpoint=checkpoints/$(SPACE)-scratch

# Plain PPO with the scratch recipe's update, started from the shipped scratch policy and its critic at a fixed enemy
# a_max 0.45: the sampled policy must stay >= 95% on 1000 fresh group episodes after every chunk of 5M decisions.
stability-check: $(STAMP)
	$(BIN)/python benchmarks/stability_check.py --json runs/stability-check.json

# Success rates of every scripted policy, 1000 episodes a cell, enemy a_max 0.45 to 0.9.
baselines: $(STAMP)
	$(BIN)/python benchmarks/scripted_baselines.py --episodes 1000 --out docs/baselines

# The §3.3.3 ablation: PPO from scratch (the scratch preset) with eq. (48)'s potential form (the preset's), eq. (48) as
# printed and its success term alone, SEEDS seeds each, one seed a run of about 15 min. The potential arm's seeds are
# the runs of `make scratch-runs SPACE=bio`, the dense arm's seed 0 runs/bio-dense-s0 where they exist (their config
# checked to be the ablation's); the others are trained.
SEEDS ?= 3
ablation-reward: $(STAMP)
	$(BIN)/python benchmarks/reward_ablation.py --out docs/ablations --runs runs/ablation-reward --seeds $(SEEDS) \
		--reuse 'potential=runs/bio-scratch-s{seed}' --reuse 'dense=runs/bio-dense-s{seed}'

# The grouping mechanism vs one MAPPO policy trained directly on 8 and 12 UAVs, the same budget, 3 seeds each.
ablation-grouping: $(STAMP)
	$(BIN)/python benchmarks/grouping_ablation.py --out docs/ablations --runs runs/ablation-grouping

clean:
	rm -rf $(VENV) results .pytest_cache .hypothesis
