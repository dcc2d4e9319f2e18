# ccgen: the two commands are `make` (environment, build, the paper's experiment)
# and `make test` (the whole suite, check-generated included).

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
CCGEN  := $(VENV)/bin/ccgen
STAMP  := $(VENV)/.installed-stamp
SHARED ?= ../shared

.PHONY: all venv generate build paper figures test check-generated contract clean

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

# The paper's Figures 6, 7, 8 and the settling numbers beside the paper's.
figures: build
	$(CCGEN) figures --output-dir out/figures

# Regenerate into a temporary tree and compare byte for byte with the committed one.
check-generated: $(STAMP)
	@tmp=$$(mktemp -d) && trap 'rm -rf "$$tmp"' EXIT && \
	  $(CCGEN) generate --quiet --output-dir "$$tmp" && \
	  if diff -ru generated "$$tmp"; then echo "check-generated: generated/ is current"; \
	  else echo "check-generated: generated/ is stale; run 'make generate' and commit" >&2; exit 1; fi

contract: build
	@if [ -f $(SHARED)/checks/contract.py ]; then $(PY) $(SHARED)/checks/contract.py; \
	  else echo "contract: $(SHARED)/checks/contract.py not found; skipped"; fi

# Cross-compile the generated rpdr code for a Cortex-M4F (double and float builds), check it on
# host-computed test vectors under QEMU, print size and stack tables; products in build/embedded/.
# Why system emulation with semihosting, not user-mode: embedded/README.md and embedded/embedded.mk.
.PHONY: embedded
embedded: $(STAMP)
	@$(MAKE) --no-print-directory -f embedded/embedded.mk PY=$(PY) CCGEN=$(CCGEN)

# Instruction counts per call under callgrind, against the budgets (exit 1 when over).
.PHONY: wcet
wcet: build
	$(PY) bench/wcet.py

test: $(STAMP) check-generated
	$(PY) -m pytest
	@$(MAKE) --no-print-directory contract

clean:
	rm -rf build out .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
