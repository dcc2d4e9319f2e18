# embedded.mk - `make embedded`: the generated rpdr code (double and float) and the Delta's (float) cross-compiled
# for a Cortex-M4F, checked under QEMU, with size and stack reports. Run from the repository root through the top-level Makefile's `embedded`
# target (which passes PY and CCGEN); see embedded/README.md for the choices made here.
#
# Why system emulation with semihosting, not user-mode (qemu-arm): the target is a bare-metal
# microcontroller, and user-mode emulation only runs Linux executables -- it would need an
# A-profile Linux libc, its own start-up, and a Linux syscall layer the real board never has.
# `qemu-system-arm -M mps2-an386` models the Cortex-M4 itself: the M-profile vector table and
# reset sequence, the CPACR-gated FPU, the fpv4-sp-d16 register file and the memory map, so the
# very image that would be flashed (our vector table, linker script, start-up and newlib) is what
# runs. Semihosting gives that image printf and an exit status through the debugger channel
# (bkpt 0xab), without a UART driver, and QEMU's process exit status follows exit().

PY      ?= .venv/bin/python
CCGEN   ?= .venv/bin/ccgen
ARM_CC  ?= arm-none-eabi-gcc
QEMU    ?= qemu-system-arm
OUT     := build/embedded
BUILDS  := double float delta-float

ARCH     := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
STRICT   := -O2 -std=c99 -Wall -Wextra -Werror -pedantic
SECTIONS := -ffunction-sections -fdata-sections
ANALYSIS := -fstack-usage -fcallgraph-info=su
LDFLAGS  := $(ARCH) -nostartfiles --specs=rdimon.specs -T embedded/mps2-an386.ld -Wl,--gc-sections
LDLIBS   := -lm
QEMU_RUN := $(QEMU) -M mps2-an386 -nographic -semihosting -kernel

# Each build's mechanism, real type and sources: the committed double tree, and float trees generated here.
MECH_double := rpdr
MECH_float  := rpdr
MECH_delta-float := delta
REAL_double := double
REAL_float  := float
REAL_delta-float := float
SRC_double := generated/rpdr
SRC_float  := $(OUT)/float-gen/rpdr
SRC_delta-float := $(OUT)/float-gen/delta
LIB_double := --generated generated --build build
LIB_float  := --generated $(OUT)/float-gen --build $(OUT)/float-lib
LIB_delta-float := $(LIB_float)

gen_objs = $(foreach p,model controller plant,$(OUT)/$(1)/$(MECH_$(1))_$(p).o)

.PHONY: all float-gen check-and-report
.SUFFIXES:

all: float-gen
	@$(MAKE) --no-print-directory -f embedded/embedded.mk check-and-report

float-gen:
	@command -v $(ARM_CC) >/dev/null || { echo "embedded: $(ARM_CC) not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)" >&2; exit 1; }
	@command -v $(QEMU) >/dev/null || { echo "embedded: $(QEMU) not found (apt-get install qemu-system-arm)" >&2; exit 1; }
	$(CCGEN) generate --quiet --real float --mechanism rpdr --mechanism delta --output-dir $(OUT)/float-gen

# ---- per-build rules ---------------------------------------------------------------------------
# $(1): double, float or delta-float
define BUILD_RULES
$(OUT)/$(1)/%.o: $(SRC_$(1))/%.c $(wildcard $(SRC_$(1))/*.h $(SRC_$(1))/*.inc) | $(OUT)/$(1)/
	$(ARM_CC) $(ARCH) $(STRICT) $(SECTIONS) $(ANALYSIS) -c $$< -o $$@

$(OUT)/$(1)/startup.o: embedded/startup.c | $(OUT)/$(1)/
	$(ARM_CC) $(ARCH) $(STRICT) $(SECTIONS) -c $$< -o $$@

$(OUT)/$(1)/vectors.h: embedded/vectors.py $(wildcard $(SRC_$(1))/*) experiments/paper.toml experiments/paper_ideal.toml | $(OUT)/$(1)/
	$(PY) embedded/vectors.py --mechanism $(MECH_$(1)) --real $(REAL_$(1)) $(LIB_$(1)) --output $$@

$(OUT)/$(1)/check.o: embedded/check.c $(OUT)/$(1)/vectors.h embedded/emb_names.h $(SRC_$(1))/$(MECH_$(1)).h
	$(ARM_CC) $(ARCH) $(STRICT) $(SECTIONS) -DMECH=$(MECH_$(1)) -I$(SRC_$(1)) -I$(OUT)/$(1) -c $$< -o $$@

$(OUT)/$(1)/size_controller.o: embedded/size_main.c embedded/emb_names.h $(SRC_$(1))/$(MECH_$(1)).h | $(OUT)/$(1)/
	$(ARM_CC) $(ARCH) $(STRICT) $(SECTIONS) -DEMB_REAL=$(REAL_$(1)) -DMECH=$(MECH_$(1)) -I$(SRC_$(1)) -c $$< -o $$@

$(OUT)/$(1)/size_controller_plant.o: embedded/size_main.c embedded/emb_names.h $(SRC_$(1))/$(MECH_$(1)).h | $(OUT)/$(1)/
	$(ARM_CC) $(ARCH) $(STRICT) $(SECTIONS) -DEMB_REAL=$(REAL_$(1)) -DMECH=$(MECH_$(1)) -DWITH_PLANT -I$(SRC_$(1)) -c $$< -o $$@

$(OUT)/$(1)/check.elf: $(OUT)/$(1)/check.o $(OUT)/$(1)/startup.o $(call gen_objs,$(1)) embedded/mps2-an386.ld
	$(ARM_CC) $(LDFLAGS) -Wl,-Map=$$(@:.elf=.map) -o $$@ $$(filter %.o,$$^) $(LDLIBS)

$(OUT)/$(1)/size_controller.elf: $(OUT)/$(1)/size_controller.o $(OUT)/$(1)/startup.o $(OUT)/$(1)/$(MECH_$(1))_model.o $(OUT)/$(1)/$(MECH_$(1))_controller.o embedded/mps2-an386.ld
	$(ARM_CC) $(LDFLAGS) -Wl,-Map=$$(@:.elf=.map) -o $$@ $$(filter %.o,$$^) $(LDLIBS)

$(OUT)/$(1)/size_controller_plant.elf: $(OUT)/$(1)/size_controller_plant.o $(OUT)/$(1)/startup.o $(call gen_objs,$(1)) embedded/mps2-an386.ld
	$(ARM_CC) $(LDFLAGS) -Wl,-Map=$$(@:.elf=.map) -o $$@ $$(filter %.o,$$^) $(LDLIBS)
endef
$(foreach b,$(BUILDS),$(eval $(call BUILD_RULES,$(b))))

$(OUT)/%/:
	@mkdir -p $@

ELFS := $(foreach b,$(BUILDS),$(OUT)/$(b)/check.elf $(OUT)/$(b)/size_controller.elf $(OUT)/$(b)/size_controller_plant.elf)

# Run both builds (the second even when the first fails), then the reports; fail if either failed.
check-and-report: $(ELFS)
	@status=0; for b in $(BUILDS); do \
	  echo "embedded: \$$ $(QEMU_RUN) $(OUT)/$$b/check.elf"; \
	  t0=$$(date +%s%N); \
	  timeout 120 $(QEMU_RUN) $(OUT)/$$b/check.elf </dev/null >$(OUT)/$$b/check.out 2>&1; rc=$$?; \
	  t1=$$(date +%s%N); \
	  grep -v '^stack-measured ' $(OUT)/$$b/check.out; \
	  echo "embedded: $$b build: QEMU exit status $$rc after $$(( (t1 - t0) / 1000000 )) ms"; \
	  [ $$rc -eq 0 ] || status=1; \
	done; \
	$(PY) embedded/report.py $(OUT) || status=1; \
	exit $$status
