# ccgen: the two commands are `make` (environment, build, the paper's experiment)
# and `make test` (the whole suite: pytest, whose test_reproducibility is check-generated's
# comparison, then the fuzzers and the contract). `make test-fast` is the quick tier.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
CCGEN  := $(VENV)/bin/ccgen
STAMP  := $(VENV)/.installed-stamp
SHARED ?= ../shared

.PHONY: all venv generate build paper figures test test-fast typecheck check-generated contract clean harness fuzz bench wheel-check

all: paper

$(STAMP): pyproject.toml
	@$(PYTHON) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "ccgen needs Python 3.11 or later; set PYTHON=")'
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $@

venv: $(STAMP)

generate: $(STAMP)
	$(CCGEN) generate

build: $(STAMP)
	$(CCGEN) build

out/paper_ideal.csv: build experiments/paper_ideal.toml
	$(CCGEN) simulate --experiment experiments/paper_ideal.toml --output $@

paper: build out/paper_ideal.csv
	$(CCGEN) simulate --experiment experiments/paper.toml --output out/paper.csv
	$(CCGEN) plot out/paper.csv --overlay out/paper_ideal.csv --output out/paper.png

# The paper's Figures 6, 7, 8 and the settling numbers beside the paper's; then the paper's run and the
# Delta's drawn moving (out/paper.gif, out/delta.gif: ccgen animate, in real time at 30 frames/s).
figures: build
	$(CCGEN) figures --output-dir out/figures
	$(CCGEN) simulate --experiment experiments/paper.toml --output out/paper.csv
	$(CCGEN) animate out/paper.csv --mechanism rpdr --experiment experiments/paper.toml --output out/paper.gif
	$(CCGEN) simulate --experiment experiments/delta.toml --output out/delta.csv
	$(CCGEN) animate out/delta.csv --mechanism delta --experiment experiments/delta.toml --output out/delta.gif

# Regenerate into a temporary tree and compare byte for byte with the committed one.
check-generated: $(STAMP)
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	  $(CCGEN) generate --quiet --output-dir "$$tmp" && \
	  if diff -ru -x __init__.py -x __pycache__ generated "$$tmp"; then echo "check-generated: generated/ is current"; \
	  else echo "check-generated: generated/ is stale; run 'make generate' and commit" >&2; exit 1; fi

contract: build
	@if [ -f $(SHARED)/checks/contract.py ]; then $(PY) $(SHARED)/checks/contract.py; \
	  else echo "contract: $(SHARED)/checks/contract.py not found; skipped"; fi

# Cross-compile the generated rpdr code (double and float builds) and the Delta's (float) for a Cortex-M4F, check them on
# host-computed test vectors under QEMU, print size and stack tables; products in build/embedded/.
# Why system emulation with semihosting, not user-mode: embedded/README.md and embedded/embedded.mk.
.PHONY: embedded
embedded: $(STAMP)
	@$(MAKE) --no-print-directory -f embedded/embedded.mk PY=$(PY) CCGEN=$(CCGEN)

# Instruction counts per call under callgrind, against the budgets (exit 1 when over).
.PHONY: wcet
wcet: build
	$(PY) bench/wcet.py

# Every implementation side by side (a few minutes): a markdown table, out/bench.json and the
# scaling plots out/bench_*.png, then generation time against the DOF (out/gen_scaling.json),
# then `ccgen sweep`'s throughput, 2,000 paper runs on 1 and 2 workers (out/sweep_throughput.json, ~4 min).
# MuJoCo, the second closed-loop baseline, is a core dependency (in the venv).
.PHONY: bench
bench: build
	$(PY) bench/bench.py
	$(PY) bench/gen_scaling.py
	$(PY) bench/sweep_throughput.py
	$(PY) bench/identify_run.py

# A wheel in a throwaway venv, used from an empty folder: every CLI command and the README's Python session.
wheel-check:
	bash .ci/wheel-check

# Everything, each piece of work once: generated/ is regenerated and compared once, inside pytest
# (tests/test_reproducibility.py), and libFuzzer runs here only (not in tests/test_harness.py).
# pytest on PYTEST_WORKERS processes (pytest-xdist), a test file each at a time (--dist loadfile: a module's
# fixtures are built once, in one process): 620 s on this project's 2-core machines, against 1,253 s on one.
PYTEST_WORKERS ?= 2
PYTEST_PAR     := -n $(PYTEST_WORKERS) --dist loadfile
test: $(STAMP)
	$(PY) -m pytest $(PYTEST_PAR)
	@$(MAKE) --no-print-directory fuzz
	@$(MAKE) --no-print-directory contract

# The quick tier (about two minutes on two processes): derivation, generation and every built-in's numeric comparisons;
# the tests marked `slow` (C tools, long runs, many subprocesses, the benchmark) are left to `make test`.
test-fast: $(STAMP)
	$(PY) -m pytest $(PYTEST_PAR) -m "not slow"

# mypy over codegen/ ([tool.mypy] in pyproject.toml); CI runs it after the suite.
typecheck: $(STAMP)
	$(PY) -m mypy

clean:
	rm -rf build out .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +

# ---- C robustness tools (tests/c): sanitizers, valgrind, libFuzzer -------------------
# One harness and one fuzz target for every mechanism (-DMECH=<m> -DMECHU=<M>);
# everything is built under build/ (gitignored). tests/test_harness.py runs the same
# builds and the soak from pytest.
#   make harness   every entry point on edge vectors under ASan+UBSan (all mechanisms),
#                  then under valgrind (VALGRIND_MECHS); prints `harness: N passed, N failed`
#   make fuzz      libFuzzer: FUZZ_SECONDS on FUZZ_MECH, FUZZ_OTHER_SECONDS on the others;
#                  crashes go to build/fuzz/artifacts-<m>/, the corpus stays in build/fuzz/corpus-<m>/
# every built-in mechanism
C_MECHS        := $(sort $(basename $(notdir $(wildcard codegen/mechanisms/*.toml))))
VALGRIND_MECHS ?= rpdr rrr3
FUZZ_MECH      ?= rpdr
FUZZ_SECONDS   ?= 60
FUZZ_OTHER_SECONDS ?= 5
FUZZ_FLAGS     ?=
SAN_CC         ?= clang
VG_CC          ?= gcc
HARNESS_CFLAGS := -std=c99 -g -O1 -Wall -Wextra
SANITIZE       := -fsanitize=address,undefined,float-divide-by-zero -fno-sanitize-recover=all -fno-omit-frame-pointer
C_TOOL_HDRS    := tests/c/common.h tests/c/checks.h tests/c/checks_core.h tests/c/checks_model.h tests/c/checks_control.h
# the harness: the runner and one source per family of cases (tests/c/harness.h lists them)
HARNESS_SRCS   := tests/c/harness.c tests/c/harness_model.c tests/c/harness_boundaries.c tests/c/harness_null.c \
                  tests/c/harness_friction.c tests/c/harness_controller.c tests/c/harness_controller_safety.c \
                  tests/c/harness_plant.c
mech_flags = -DMECH=$(1) -DMECHU=$(shell echo $(1) | tr a-z A-Z) -Igenerated/$(1) -Itests/c
mech_srcs = $(wildcard generated/$(1)/*.c)
mech_deps = $(wildcard generated/$(1)/*.c generated/$(1)/*.h generated/$(1)/*.inc)

.SECONDEXPANSION:
build/harness/%-asan: $(HARNESS_SRCS) tests/c/harness.h $(C_TOOL_HDRS) $$(call mech_deps,$$*)
	@mkdir -p $(@D)
	$(SAN_CC) $(HARNESS_CFLAGS) $(SANITIZE) $(call mech_flags,$*) $(HARNESS_SRCS) $(call mech_srcs,$*) -lm -o $@

# valgrind 3.19 cannot read clang 14's DWARF 5, hence gcc; no sanitizers, -O1 -g
build/harness/%-vg: $(HARNESS_SRCS) tests/c/harness.h $(C_TOOL_HDRS) $$(call mech_deps,$$*)
	@mkdir -p $(@D)
	$(VG_CC) $(HARNESS_CFLAGS) $(call mech_flags,$*) $(HARNESS_SRCS) $(call mech_srcs,$*) -lm -o $@

build/fuzz/%-fuzz: tests/c/fuzz.c $(C_TOOL_HDRS) $$(call mech_deps,$$*)
	@mkdir -p $(@D)
	@echo 'int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n) { (void)d; (void)n; return 0; }' \
	  > $(@D)/.probe.c && clang -fsanitize=fuzzer $(@D)/.probe.c -o $(@D)/.probe 2>/dev/null \
	  || { echo "fuzz: clang cannot link libFuzzer; install it: apt-get install -y libclang-rt-14-dev" >&2; exit 1; }
	clang $(HARNESS_CFLAGS) -fsanitize=fuzzer,address,undefined,float-divide-by-zero -fno-sanitize-recover=all \
	  $(call mech_flags,$*) $< $(call mech_srcs,$*) -lm -o $@

# The tests/data mechanisms with planar `outputs` (of the built-ins only the spatial delta and stewart list
# any, and they are in C_MECHS): generated into build/data-gen/<m>/, then the same harness and fuzz target (build/data-harness/<m>-asan,
# build/data-fuzz/<m>-fuzz), so the outputs entry points get the sanitizer, edge-vector and fuzz coverage.
DATA_C_MECHS   := mylinkout rrr3out
data_flags = -DMECH=$(1) -DMECHU=$(shell echo $(1) | tr a-z A-Z) -Ibuild/data-gen/$(1) -Itests/c
# the manifest is the generated tree's stamp: precious, never removed as an intermediate of the pattern rules
.PRECIOUS: build/data-gen/%/manifest.json
build/data-gen/%/manifest.json: tests/data/%.toml $(STAMP)
	$(CCGEN) generate --mechanism $< --output-dir build/data-gen --quiet

build/data-harness/%-asan: $(HARNESS_SRCS) tests/c/harness.h $(C_TOOL_HDRS) build/data-gen/%/manifest.json
	@mkdir -p $(@D)
	$(SAN_CC) $(HARNESS_CFLAGS) $(SANITIZE) $(call data_flags,$*) $(HARNESS_SRCS) build/data-gen/$*/*.c -lm -o $@

build/data-fuzz/%-fuzz: tests/c/fuzz.c $(C_TOOL_HDRS) build/data-gen/%/manifest.json
	@mkdir -p $(@D)
	clang $(HARNESS_CFLAGS) -fsanitize=fuzzer,address,undefined,float-divide-by-zero -fno-sanitize-recover=all \
	  $(call data_flags,$*) $< build/data-gen/$*/*.c -lm -o $@

build/soak/%-soak: tests/c/soak.c tests/c/common.h $$(call mech_deps,$$*)
	@mkdir -p $(@D)
	cc -std=c99 -O2 -Wall -Wextra $(call mech_flags,$*) $< $(call mech_srcs,$*) -lm -o $@

harness: $(C_MECHS:%=build/harness/%-asan) $(DATA_C_MECHS:%=build/data-harness/%-asan) \
         $(VALGRIND_MECHS:%=build/harness/%-vg)
	@fail=0; \
	for h in $(C_MECHS:%=build/harness/%-asan) $(DATA_C_MECHS:%=build/data-harness/%-asan); do \
	  echo "== harness $$(basename $$h -asan) (ASan + UBSan)"; $$h || fail=1; \
	done; \
	for m in $(VALGRIND_MECHS); do \
	  echo "== harness $$m (valgrind)"; \
	  valgrind -q --error-exitcode=1 --leak-check=full build/harness/$$m-vg --no-fork --quick || fail=1; \
	done; \
	exit $$fail

fuzz: $(C_MECHS:%=build/fuzz/%-fuzz) $(DATA_C_MECHS:%=build/data-fuzz/%-fuzz)
	@fail=0; \
	for f in $(C_MECHS:%=build/fuzz/%-fuzz) $(DATA_C_MECHS:%=build/data-fuzz/%-fuzz); do \
	  m=$$(basename $$f -fuzz); \
	  if [ $$m = $(FUZZ_MECH) ]; then s=$(FUZZ_SECONDS); else s=$(FUZZ_OTHER_SECONDS); fi; \
	  [ "$$s" -gt 0 ] || continue; \
	  mkdir -p build/fuzz/corpus-$$m build/fuzz/artifacts-$$m; \
	  echo "== fuzz $$m for $$s s (log: build/fuzz/$$m.log)"; \
	  if $$f -max_total_time=$$s -timeout=10 -print_final_stats=1 $(FUZZ_FLAGS) \
	       -artifact_prefix=build/fuzz/artifacts-$$m/ build/fuzz/corpus-$$m > build/fuzz/$$m.log 2>&1; then \
	    grep -E '^(Done|stat::number_of_executed_units|stat::average_exec_per_sec)' build/fuzz/$$m.log; \
	  else \
	    fail=1; echo "fuzz $$m: FAILED (inputs in build/fuzz/artifacts-$$m/); from build/fuzz/$$m.log:"; \
	    grep -v -E '^(#[0-9]|[[:space:]]+NEW_FUNC|INFO:|MS: )' build/fuzz/$$m.log | tail -n 40; \
	  fi; \
	done; \
	exit $$fail
