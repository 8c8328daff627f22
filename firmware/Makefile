# firmware/Makefile — DTRAS rig MCU firmware (link protocol v2) for the ATmega2560 (Arduino
# Mega) and the ATmega128 (thesis board), its host unit tests and the simavr HIL harness.
#   make            both ELFs + .hex, size report and budget check, the HIL harness
#   make test       host unit tests of the portable code (protocol and safety logic)
#   make fuzz-replay  the C decoder over the seed corpus (and any libFuzzer corpus)
#   make fuzz       libFuzzer on the C decoder (clang), FUZZ_SECONDS (default 60)
#   make hil-smoke  the firmware in simavr behind a pty, checked by hil/smoke.py
# Must not: build anything outside firmware/build, or need network access.

BUILD := build
MCUS := atmega2560 atmega128
PORTABLE := src/crc16.c src/cobs.c src/link.c src/rig.c src/um7.c
AVR_SRC := $(PORTABLE) src/main_avr.c

AVR_CC := avr-gcc
AVR_OBJCOPY := avr-objcopy
AVR_SIZE := avr-size
# Build options, e.g. make EXTRA_DEFS="-DTELEMETRY_HZ=200 -DDUTY_CEILING=7000" (docs/hardware.md)
EXTRA_DEFS ?=
AVR_CFLAGS := -std=gnu11 -Os -Wall -Wextra -Werror -DF_CPU=16000000ul -ffunction-sections \
	-fdata-sections -fshort-enums -Isrc $(EXTRA_DEFS)
AVR_LDFLAGS := -Wl,--gc-sections

# Budgets (bytes): flash = .text + .data, RAM = .data + .bss (static; the rest is stack,
# which needs about 200 bytes at most here: no recursion, shallow calls).
FLASH_BUDGET_atmega2560 := 32768
RAM_BUDGET_atmega2560 := 4096
FLASH_BUDGET_atmega128 := 32768
RAM_BUDGET_atmega128 := 2048

HOST_CC ?= gcc
HOST_CFLAGS := -std=c11 -Wall -Wextra -Werror -O1 -g
SANITIZE ?= -fsanitize=address,undefined -fno-sanitize-recover=undefined

SIMAVR_CFLAGS := $(shell pkg-config --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
SIMAVR_LIBS := $(shell pkg-config --libs simavr 2>/dev/null || echo -lsimavr) -lutil -lm

.PHONY: all elf sizes test fuzz-replay fuzz hil-smoke clean
all: elf sizes $(BUILD)/dtras-hil

elf: $(foreach m,$(MCUS),$(BUILD)/dtras-$(m).elf $(BUILD)/dtras-$(m).hex)

$(BUILD)/dtras-%.elf: $(AVR_SRC) src/*.h boards/%.h | $(BUILD)
	$(AVR_CC) -mmcu=$* $(AVR_CFLAGS) -DBOARD_HEADER='"../boards/$*.h"' $(AVR_LDFLAGS) -o $@ $(AVR_SRC)

$(BUILD)/dtras-%.hex: $(BUILD)/dtras-%.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# Print avr-size and fail when a chip is over its budget.
sizes: elf
	@for m in $(MCUS); do \
	  case $$m in atmega2560) fb=$(FLASH_BUDGET_atmega2560); rb=$(RAM_BUDGET_atmega2560); fc=262144; rc=8192;; \
	              atmega128) fb=$(FLASH_BUDGET_atmega128); rb=$(RAM_BUDGET_atmega128); fc=131072; rc=4096;; esac; \
	  $(AVR_SIZE) $(BUILD)/dtras-$$m.elf; \
	  set -- $$($(AVR_SIZE) $(BUILD)/dtras-$$m.elf | tail -1); \
	  flash=$$(($$1 + $$2)); ram=$$(($$2 + $$3)); \
	  echo "$$m: flash $$flash B of $$fc (budget $$fb), static RAM $$ram B of $$rc (budget $$rb)"; \
	  if [ $$flash -gt $$fb ] || [ $$ram -gt $$rb ]; then echo "$$m: OVER BUDGET" >&2; exit 1; fi; \
	done

$(BUILD)/dtras-hil: hil/harness.c src/um7.c src/um7.h | $(BUILD)
	$(HOST_CC) -std=gnu11 -Wall -Wextra -Werror -O2 $(SIMAVR_CFLAGS) -o $@ hil/harness.c src/um7.c $(SIMAVR_LIBS)

$(BUILD)/host_tests: test/host_tests.c $(PORTABLE) src/*.h | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) $(SANITIZE) -o $@ test/host_tests.c $(PORTABLE)

test: $(BUILD)/host_tests
	./$(BUILD)/host_tests ../tests/data/link_frames.txt

$(BUILD)/fuzz_replay: test/fuzz_replay.c test/fuzz_one.h $(PORTABLE) src/*.h | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) $(SANITIZE) -o $@ test/fuzz_replay.c $(PORTABLE)

fuzz-replay: $(BUILD)/fuzz_replay
	python3 tools/make_seed_corpus.py ../tests/data/link_frames.txt $(BUILD)/seeds
	./$(BUILD)/fuzz_replay $(BUILD)/seeds $(wildcard ../fuzz/corpus/link_decoder) $(wildcard $(BUILD)/fuzz-corpus)

FUZZ_SECONDS ?= 60
$(BUILD)/fuzz_libfuzzer: test/fuzz_libfuzzer.c test/fuzz_one.h $(PORTABLE) src/*.h | $(BUILD)
	clang -std=c11 -g -O1 -fsanitize=fuzzer,address,undefined -o $@ test/fuzz_libfuzzer.c $(PORTABLE)

fuzz: $(BUILD)/fuzz_libfuzzer
	python3 tools/make_seed_corpus.py ../tests/data/link_frames.txt $(BUILD)/seeds
	mkdir -p $(BUILD)/fuzz-corpus
	./$(BUILD)/fuzz_libfuzzer -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 $(BUILD)/fuzz-corpus $(BUILD)/seeds

hil-smoke: all
	python3 hil/smoke.py atmega2560
	python3 hil/smoke.py atmega128

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
