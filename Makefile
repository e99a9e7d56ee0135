# hoi — one entry point for people and CI alike.
# `make install` is idempotent: a venv in .venv, the CPU build of torch, the package in
# editable mode, and the system libraries headless MuJoCo rendering needs (apt, when missing).

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.installed
# NOTE: an unpinned torch pulls a multi-GB CUDA build; 2.13.0 (CPU) lies on these machines' disk.
TORCH_PIN ?= torch==2.13.0
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
OUT ?= out

.PHONY: install sysdeps test test-matrix test-slow lint format demo bench train-hand train-body train-hoi ablate-hand ablate-body ablate-hoi report evaluate render clean-venv

install: $(STAMP)

$(STAMP): setup.cfg pyproject.toml
	@$(MAKE) --no-print-directory sysdeps
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q "$(TORCH_PIN)"
	$(PIP) install -q -e ".[dev]" "$(TORCH_PIN)"
	@touch $(STAMP)

# System libraries for headless rendering (EGL / OSMesa via Mesa). Installed only when missing.
sysdeps:
	@if ! ldconfig -p | grep -q libEGL.so.1 || ! ldconfig -p | grep -q libGL.so.1; then \
		echo "installing Mesa EGL/GL libraries (apt)"; \
		SUDO=$$( [ "$$(id -u)" = 0 ] && echo "" || echo sudo ); \
		$$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
			libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 >/dev/null; \
	fi

test: install
	$(PY) -m pytest -q -n 2 tests

# The suite under every threading and BLAS path this machine kind offers: torch with 1 and 2
# threads, OpenBLAS with its own core detection and with a forced older kernel set. Results
# that depend on one path (exact float equality across batch sizes, threads or kernels) fail
# in one of the four runs.
MATRIX_CORETYPE ?= Haswell
test-matrix: install
	@set -e; for threads in 1 2; do for core in "" $(MATRIX_CORETYPE); do \
		echo "== torch threads $$threads, OPENBLAS_CORETYPE=$${core:-unset}"; \
		if [ -n "$$core" ]; then export OPENBLAS_CORETYPE=$$core; else unset OPENBLAS_CORETYPE; fi; \
		HOI_TEST_TORCH_THREADS=$$threads $(PY) -m pytest -q -n 2 tests; \
	done; done

test-slow: install
	$(PY) -m pytest -q -n 2 --dist loadfile -m slow tests

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: install
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

# The shipped hand-object policy synthesises a grasp motion for DEMO_OBJECT into out/demo/
# (mp4, SMPL-X motion .npz, contact sheet, metrics); any object: python -m hoi_agents.synthesize
# DEMO_SEED: a held-out episode in which the shipped policy grasps and lifts the free box (it
# does so in all 10 held-out box episodes of its report, carrying it 10 cm up for 4.4-5.0 s;
# the procedural mug in 4 of 10: DEMO_OBJECT=mug_procedural DEMO_SEED=10000).
DEMO_OBJECT ?= box
DEMO_SEED ?= 10003
DEMO_ARGS ?=
demo: install
	$(PY) -m hoi_agents.synthesize --object $(DEMO_OBJECT) --seed $(DEMO_SEED) --out $(OUT)/demo $(DEMO_ARGS)

# Skill priors (CPU presets: under an hour each on 2 cores). A killed run resumes with
#   $(PY) -m hoi_agents.train hand --resume runs/hand_cpu-000
PRESET ?= cpu
RUNS ?= runs
train-hand: install
	$(PY) -m hoi_agents.train hand --config $(PRESET) --out $(RUNS)

train-body: install
	$(PY) -m hoi_agents.train body --config $(PRESET) --out $(RUNS)

# Ablation table of a prior or the hand-object policy (variants:
# hoi_agents/training/presets/ablations/<kind>.yaml), every variant on one budget; rerun after
# a kill to resume:
#   make ablate-body [ABLATE_ARGS="--steps 300000 --variants all_fixes,shipped"]
#   make ablate-hoi [ABLATE_ARGS="--variants full,joint_space --objects mug sphere"]
ABLATE_ARGS ?=
ablate-hand: install
	$(PY) -m hoi_agents.ablate hand --preset $(PRESET) --out $(OUT)/ablation $(ABLATE_ARGS)

ablate-body: install
	$(PY) -m hoi_agents.ablate body --preset $(PRESET) --out $(OUT)/ablation $(ABLATE_ARGS)

ablate-hoi: install
	$(PY) -m hoi_agents.ablate hoi --preset $(PRESET) --out $(OUT)/ablation $(ABLATE_ARGS)

# Hand-object policy over the shipped priors; resume: python -m hoi_agents.train hoi --resume RUN
# At PRESET=cpu it trains hoi_cpu_clone, the preset of the shipped policy (the plain hoi_cpu,
# the paper's latent policy with residuals, stays the ablation runner's base: --config cpu).
HOI_PRESET ?= $(if $(filter cpu,$(PRESET)),hoi_cpu_clone,$(PRESET))
train-hoi: install
	$(PY) -m hoi_agents.train hoi --config $(HOI_PRESET) --out $(RUNS)

# Figures of a trained prior: make report RUN=runs/hand_cpu-000 [REPORT_ARGS="--latents 8"]
REPORT_ARGS ?=
report: install
	@test -n "$(RUN)" || { echo "usage: make report RUN=runs/<run-dir>"; exit 2; }
	$(PY) -m hoi_agents.report $(RUN) $(REPORT_ARGS)

# Paper metrics (Table 2 layout) of motion files or a policy run:
#   make evaluate MOTIONS="a.npz b.npz" OBJECT=mug   |   make evaluate POLICY=runs/body_cpu-000
OBJECT ?= mug
EPISODES ?= 10
evaluate: install
	@if [ -n "$(POLICY)" ]; then \
		$(PY) -m hoi_agents.evaluate --policy $(POLICY) --object $(OBJECT) --split test \
			--episodes $(EPISODES) --out $(OUT)/eval --seed 0; \
	elif [ -n "$(MOTIONS)" ]; then \
		$(PY) -m hoi_agents.evaluate --motion $(MOTIONS) --object $(OBJECT) --split test \
			--out $(OUT)/eval --with-and-without-smoothing --seed 0; \
	else echo "usage: make evaluate POLICY=runs/<run> | MOTIONS=\"f1.npz ...\""; exit 2; fi

# Headless video: make render MOTION=file.npz | make render POLICY=runs/body_cpu-000
render: install
	@if [ -n "$(POLICY)" ]; then \
		$(PY) -m hoi_agents.render --policy $(POLICY) --out $(OUT)/render/policy.mp4 --overlay; \
	elif [ -n "$(MOTION)" ]; then \
		$(PY) -m hoi_agents.render --motion $(MOTION) --out $(OUT)/render/motion.mp4 --overlay; \
	else echo "usage: make render POLICY=runs/<run> | MOTION=file.npz"; exit 2; fi

bench: install
	@mkdir -p $(OUT)/bench
	@for b in benchmarks/*.py; do \
		name=$$(basename $$b .py); echo "== $$name"; \
		$(PY) $$b | tee $(OUT)/bench/$$name.json || exit 1; \
	done

clean-venv:
	rm -rf $(VENV)
