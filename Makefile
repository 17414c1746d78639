# lamic: `make reproduce` runs every shipped config, `make test` runs the test suite.
# Only python3 and make are needed beforehand; both targets create .venv themselves.
# Both show their progress: pip's while installing, then each stage's line ([k/N] stage, what it
# wrote, its time) and learn-hyper's progress bar. QUIET=1 (for CI logs) prints only errors.
#
# Every stage is a file target runs/<run>/<artifact>.h5 that depends on its config and on the
# stage before it. Its recipe is `lamic run --until <stage> --brief`: lamic compares content, not
# times, so it reruns exactly the stale stages up to this one (an edited config reruns only what
# the edit affects) and skips the rest; the target is then touched. --brief lists only what ran
# and this stage, not the earlier stages the previous recipes listed, so each stage's line appears
# once. A second `make reproduce` does nothing.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
LAMIC  := $(BIN)/lamic
QUIET  ?=
# --quiet for pip and lamic when QUIET is set (to anything but 0 or no)
Q := $(if $(filter-out 0 no,$(QUIET)),--quiet,)

# config name -> its stages, in order, as stage:artifact
TOY_STAGES := demos:demos train-cdmp:cdmp evaluate:metrics scan:scan report:report
ARM_STAGES := demos:demos fit:gmm fuse:fused train-cdmp:cdmp learn-hyper:crkr control:control simulate:sim evaluate:metrics report:report
RUNS := toy toy_straight icub_transport
STAGES_toy := $(TOY_STAGES)
STAGES_toy_straight := $(TOY_STAGES)
STAGES_icub_transport := $(ARM_STAGES)

.PHONY: install test reproduce reproduce-sweeps compare baseline gate seeds sensitivity mutants bench clean

$(STAMP): pyproject.toml requirements.lock
	@echo "installing lamic and its dependencies into $(VENV) from requirements.lock (a few minutes the first time)"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install $(Q) --disable-pip-version-check -c requirements.lock -e '.[test]'
	touch $@

install: $(STAMP)

# The suite on one worker process per core (pytest-xdist), each test module on one worker so that its
# fixtures are made once: 330 s against 631 s on one process on the 2-core host (README, "Tests").
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadscope

# The numerical tests again under a second OpenBLAS kernel (issue 21): a test that holds only on one
# kernel's rounding or floating-point flags fails here. The second kernel is Haswell where the default
# (threadpoolctl's report, OPENBLAS_CORETYPE included) is another, else SkylakeX; a kernel this CPU
# cannot run (SkylakeX needs AVX-512; OpenBLAS does not check, and the probe dies of SIGILL) gives way to
# Sandybridge, then Nehalem. A few minutes.
.PHONY: test-kernel
KERNEL_TESTS := $(wildcard tests/test_edges_*.py) tests/test_rollout_kernel.py $(wildcard tests/test_contracts_*.py) \
	$(patsubst %,tests/test_%.py,gmm fusion dmp fields crkr crkr_packed mic metrics landscape equivalence dynamics)
# prints numpy's OpenBLAS kernel after a solve and a product have run on it (nothing if it died)
BLAS_KERNEL = $(BIN)/python -c 'import numpy, threadpoolctl; a = numpy.random.default_rng(0).random((300, 300)); \
	numpy.linalg.solve(a @ a.T + numpy.eye(300), a); \
	print(next((i["architecture"] for i in threadpoolctl.threadpool_info() if i["internal_api"] == "openblas"), ""))'
test-kernel: $(STAMP)
	@default=$$($(BLAS_KERNEL)); \
	if [ -z "$$default" ]; then echo "test-kernel: numpy's BLAS is not OpenBLAS, no second kernel to test under" >&2; exit 1; fi; \
	chosen=; for kernel in Haswell SkylakeX Sandybridge Nehalem; do \
		[ "$$kernel" = "$$default" ] && continue; \
		if [ "$$( (OPENBLAS_CORETYPE=$$kernel $(BLAS_KERNEL); true) 2>/dev/null)" = "$$kernel" ]; then chosen=$$kernel; break; fi; \
		echo "test-kernel: OpenBLAS's $$kernel kernel does not run on this CPU"; \
	done; \
	if [ -z "$$chosen" ]; then echo "test-kernel: no second OpenBLAS kernel runs on this CPU" >&2; exit 1; fi; \
	echo "test-kernel: OpenBLAS's kernel here is $$default; the numerical tests under OPENBLAS_CORETYPE=$$chosen"; \
	OPENBLAS_CORETYPE=$$chosen $(BIN)/python -m pytest -q $(KERNEL_TESTS)

# $(call stage_rules,run): one rule per stage, each depending on the previous stage's artifact
define stage_rules
$(eval _prev :=)
$(foreach item,$(STAGES_$(1)),$(eval $(call stage_rule,$(1),$(word 1,$(subst :, ,$(item))),runs/$(1)/$(word 2,$(subst :, ,$(item))).h5,$(_prev)))$(eval _prev := runs/$(1)/$(word 2,$(subst :, ,$(item))).h5))
endef

define stage_rule
$(3): configs/$(1).yaml $(4) | $(STAMP)
	@$(LAMIC) run --config configs/$(1).yaml --until $(2) --brief $(Q)
	@touch $(3)
endef

$(foreach run,$(RUNS),$(eval $(call stage_rules,$(run))))

reproduce: $(foreach run,$(RUNS),runs/$(run)/report.h5)
	@echo "reports written: $(foreach run,$(RUNS),reports/$(run)/report.html)"

# CI's check: every run's metrics against the committed baselines
compare: reproduce
	@for run in $(RUNS); do \
		echo "== $$run"; $(LAMIC) compare reports/$$run/metrics.json reports/baseline/$$run.json || exit $$?; \
	done

# The baselines: every shipped config under SEEDS, per metric its mean, std and tolerance
# (pipeline/experiments/baseline.py states the rule). Review and commit reports/baseline/ afterwards.
SEEDS ?= 0-9
baseline: $(STAMP)
	$(LAMIC) baseline $(foreach run,$(RUNS),--config configs/$(run).yaml) --seeds $(SEEDS)

# The gate's two powers: an unseen seed passes compare, planted regressions fail it (minutes)
gate: $(STAMP)
	$(BIN)/python -m pytest -q -s -m gate

# The arm over ten seeds (issue 22): the shipped default and the paper's reading as printed
# (configs/icub_transport_paper.yaml: field_map joint, weights cost), each with report.seeds 0-9
# (`lamic run` brings the companion runs up to date), then one page of both, the acceptance
# included, in reports/icub_transport/seeds.md. Not part of `make reproduce`, which keeps 5 seeds
# for its 90 s budget. About 6 minutes on 2 cores from an empty folder.
SEED_LIST ?= [0,1,2,3,4,5,6,7,8,9]
SEED_RUNS ?= icub_transport icub_transport_paper
seeds: $(STAMP)
	@for run in $(SEED_RUNS); do \
		$(LAMIC) run -c configs/$$run.yaml $(Q) --set 'report.seeds=$(SEED_LIST)' || exit $$?; \
	done
	$(BIN)/python -m pipeline.experiments.seeds $(SEED_RUNS) > reports/icub_transport/seeds.md.tmp
	mv reports/icub_transport/seeds.md.tmp reports/icub_transport/seeds.md
	@echo "written: reports/icub_transport/seeds.md"

# learn-hyper's sensitivity to its settings (issue 10): each setting changed ONE at a time from
# the shipped config, over seeds SENS_SEEDS, up to learn-hyper, one job at a time; then one
# Markdown table of them all, the shipped config (the reference) first. An entry is
# name:key=value[+key=value], the keys under learn_hyper; "shipped:" changes nothing. Run names
# allow letters, digits, '_' and '-' only, so 0.05 is written 0p05 in a name. About 40 min.
SENS_SEEDS ?= 0 1 2 3 4
SENS_SETTINGS ?= shipped: exploration0p1:exploration=0.1 exploration1p0:exploration=1.0 \
	ridge0p05:ridge=0.05 ridge5:ridge=5.0 bandwidth0p01:bandwidth=0.01 bandwidth0p05:bandwidth=0.05 \
	boxhigh:gamma_range=[1000.0,100000.0]+beta_range=[1.0,20.0] initial200:initial=200 \
	trials2400:trials=2400 penalty5:penalty=5.0 margin0:margin=0.0 region0p02:region=[0.02,0.02,0.02] \
	temperature0p5:temperature=0.5 temperature1:temperature=1.0 temperature4:temperature=4.0 \
	localbest:greedy=local_best modes2:modes=2

sensitivity: $(STAMP)
	@set -ef; for setting in $(SENS_SETTINGS); do \
		name=$${setting%%:*}; sets=$$(echo "$${setting#*:}" | tr '+' ' '); \
		for seed in $(SENS_SEEDS); do \
			args=""; for kv in $$sets; do args="$$args --set learn_hyper.$$kv"; done; \
			echo "== sens_$${name}_s$$seed$$args"; \
			$(LAMIC) run -c configs/icub_transport.yaml --until learn-hyper $(Q) --set 'report.seeds=[]' \
				--set run.seed=$$seed --set run.name=sens_$${name}_s$$seed $$args; \
		done; \
	done
	$(BIN)/python -m pipeline.experiments.sensitivity 'runs/sens_shipped_s*' 'runs/sens_*_s*' > reports/sensitivity.md
	@echo "written: reports/sensitivity.md"

# Mutation testing (never part of CI; about 30 min on 2 cores): mutmut mutates pipeline/core/,
# the store, the runner modules and compare ([tool.mutmut] in pyproject.toml) and runs each mutant
# against only the selected tests that reach it. A fresh campaign each time: mutants/ is rebuilt.
# TESTING.md quotes the scores and explains each equivalent survivor.
MUT_STAMP := $(VENV)/.installed-mutation
$(MUT_STAMP): $(STAMP)
	@echo "installing the mutation-testing extras into $(VENV)"
	$(BIN)/python -m pip install $(Q) --disable-pip-version-check -c requirements.lock -e '.[test,mutation]'
	touch $@

mutants: $(MUT_STAMP)
	rm -rf mutants
	$(BIN)/mutmut run --max-children 2 || true
	$(BIN)/mutmut results
	$(BIN)/python tests/mutation/summary.py

# Every run folder under runs/ and reports/ (`lamic clean --all`), never reports/baseline/ (the
# committed baselines); refused while a lamic process uses a run. Without .venv there is no lamic
# to ask, and find removes the same folders.
# The shipped sweeps (issue 16), each on a local Dask cluster with its summary in
# reports/<sweep>/summary.csv and summary.html. Not part of `make reproduce`: the arm sweep is 27
# runs. A second call computes nothing; SCHEDULER=tcp://host:8786 runs them on an existing cluster.
SWEEPS ?= obstacles toy_setup
SCHEDULER ?=
reproduce-sweeps: $(STAMP)
	@for sweep in $(SWEEPS); do \
		$(LAMIC) sweep configs/sweeps/$$sweep.yaml $(Q) $(if $(SCHEDULER),--scheduler $(SCHEDULER),) || exit $$?; \
	done
	@echo "summaries written: $(foreach s,$(SWEEPS),reports/$(s)/summary.html)"

# Scenes (issue 23): the two shipped scene configs with their report over seeds 0-4, then the
# sweeps over scenes: the moving obstacle under both readings of its field, the arm in 30 random
# scenes x 3 seeds, the toy in 30 random 2-D scenes. Some 20 minutes on 2 cores.
SCENE_CONFIGS := icub_two_obstacles icub_moving_obstacle
SCENE_SWEEPS := moving scenes toy_scenes
.PHONY: reproduce-scenes
reproduce-scenes: $(STAMP)
	@for run in $(SCENE_CONFIGS); do $(LAMIC) run -c configs/$$run.yaml $(Q) || exit $$?; done
	@for sweep in $(SCENE_SWEEPS); do \
		$(LAMIC) sweep configs/sweeps/$$sweep.yaml $(Q) $(if $(SCHEDULER),--scheduler $(SCHEDULER),) || exit $$?; \
	done
	@echo "reports written: $(foreach r,$(SCENE_CONFIGS),reports/$(r)/report.html) $(foreach s,$(SCENE_SWEEPS),reports/$(s)/summary.html)"

# Table 1 over the LASA handwriting benchmark (issue 25): the shipped configs/lasa.yaml (Sshape, its
# report in reports/lasa/), then the sweep of it over the 30 shapes x 3 obstacle positions up to
# evaluate (configs/sweeps/lasa.yaml, named lasa_shapes: runs/lasa/ is the shipped run's), whose
# summary counts where the claims hold ("Table 1 over the LASA shapes") and draws every shape:
# reports/lasa_shapes/summary.html, summary.csv, verdicts.json and fig_lasa_shapes.png. Not part
# of `make reproduce`. 1-2 minutes on 2 cores from an empty folder; a second call computes nothing.
.PHONY: reproduce-lasa
reproduce-lasa: $(STAMP)
	$(LAMIC) run -c configs/lasa.yaml $(Q)
	$(LAMIC) sweep configs/sweeps/lasa.yaml $(Q) $(if $(SCHEDULER),--scheduler $(SCHEDULER),)
	@echo "reports written: reports/lasa/report.html reports/lasa_shapes/summary.html reports/lasa_shapes/fig_lasa_shapes.png"

clean:
	@if [ -x $(LAMIC) ]; then $(LAMIC) clean --all; \
	else find runs reports -mindepth 1 -maxdepth 1 -type d -name '[A-Za-z0-9]*' ! -path reports/baseline -exec rm -rf {} + 2>/dev/null; true; fi

# Benchmarks (never part of the tests): prints the table BENCHMARKS.md quotes
bench: $(STAMP)
	$(BIN)/python benchmarks/bench.py
	$(BIN)/python benchmarks/bench_sweep.py
