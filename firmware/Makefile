# The bridge firmware (docs/firmware.md): `make` builds the AVR image and the emulator's shim,
# `make native` the pure logic for the host's tests, `make size` prints flash and SRAM use.
# Options: JOINTS (4), QUAD (4: x4 decoding; 2 or 1), BUILD (the output folder).

MCU = atmega2560
F_CPU = 16000000UL
JOINTS ?= 4
QUAD ?= 4
BUILD ?= build
OPTS = -DJOINTS=$(JOINTS) -DQUAD=$(QUAD)

AVR_CC = avr-gcc
AVR_CFLAGS = -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu11 -Wall -Wextra -Werror -ffunction-sections \
	-fdata-sections $(OPTS)
AVR_LDFLAGS = -mmcu=$(MCU) -Wl,--gc-sections
CC ?= cc
NATIVE_CFLAGS = -O2 -std=gnu11 -Wall -Wextra -Werror -fPIC $(OPTS)

PURE = src/crc16.c src/frame.c src/quad.c src/pid.c src/f32.c src/bridge.c
HEADERS = $(wildcard src/*.h)
ELF = $(BUILD)/bridge.elf

.PHONY: all avr native sim size clean

all: avr sim native

avr: $(ELF) $(BUILD)/bridge.hex size

$(ELF): $(PURE) src/main.c $(HEADERS) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(PURE) src/main.c -o $@ $(AVR_LDFLAGS)

$(BUILD)/bridge.hex: $(ELF)
	avr-objcopy -O ihex -R .eeprom $< $@

# flash (text + data) and static SRAM (data + bss); the budget check fails the build above 4 KB
size: $(ELF)
	@avr-size -A $(ELF) | awk '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} \
	  END{printf "bridge.elf: flash %d bytes (text %d + data %d) of 262144, static SRAM %d bytes (data %d + bss %d) of 8192\n", t+d, t, d, d+b, d, b; \
	  if (d+b > 4096) {print "static SRAM above the 4096-byte budget"; exit 1}}'

# the pure logic for the host: the frame reader on stdin, for the conformance test
native: $(BUILD)/frames

$(BUILD)/frames: native/frames.c $(PURE) $(HEADERS) | $(BUILD)
	$(CC) $(NATIVE_CFLAGS) -Isrc native/frames.c $(PURE) -o $@

# the firmware-in-the-loop shim over libsimavr (skipped, with a line, where simavr's headers are missing)
SIMAVR_INC = /usr/include/simavr
sim: | $(BUILD)
	@if [ -f $(SIMAVR_INC)/sim_avr.h ]; then \
	  $(MAKE) --no-print-directory $(BUILD)/libfwsim.so; \
	else echo "libsimavr-dev missing: the emulator shim is not built"; fi

$(BUILD)/libfwsim.so: sim/fwsim.c | $(BUILD)
	$(CC) -O2 -std=gnu11 -Wall -Wextra -Werror -fPIC -shared -I$(SIMAVR_INC) $< -o $@ -lsimavr

$(BUILD):
	mkdir -p $@

clean:
	rm -rf $(BUILD)
