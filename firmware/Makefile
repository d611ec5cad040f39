# origami reference board firmware for the Arduino Mega 2560 (ATmega2560, 16 MHz), bare avr-libc.
#
#   make                      build build/origami_board.elf and .hex, print the size
#   make MUXES=4 HEATERS=12   other board configurations (see src/config.h)
#   make flash PORT=/dev/ttyACM0
#   make host-check           the pure protocol logic built for this machine (for tests/test_firmware.py)
#   make guard-check          host unit tests of the heater watchdog and duty limit (for tests/test_firmware.py)
#   make sim-board            the firmware runner on simavr (needs libsimavr-dev; for tests/test_firmware.py)
#
# Needs Debian's gcc-avr, avr-libc and binutils-avr (avrdude for `make flash`).

MCU      ?= atmega2560
F_CPU    ?= 16000000UL
BAUD     ?= 115200
MUXES    ?= 2
HEATERS  ?= 12
BUILD    ?= build
PORT     ?= /dev/ttyACM0

AVR_CC   := avr-gcc
OBJCOPY  := avr-objcopy
SIZE     := avr-size
HOST_CC  ?= gcc

CONFIG   := -DF_CPU=$(F_CPU) -DBAUD=$(BAUD)UL -DMUX_COUNT=$(MUXES) -DHEATER_COUNT=$(HEATERS)
CFLAGS   := -mmcu=$(MCU) -Os -Wall -Wextra -Werror -std=c11 $(CONFIG) \
            -ffunction-sections -fdata-sections -MMD -MP
LDFLAGS  := -mmcu=$(MCU) -Wl,--gc-sections

SOURCES  := $(wildcard src/*.c)
OBJECTS  := $(SOURCES:src/%.c=$(BUILD)/%.o)
ELF      := $(BUILD)/origami_board.elf
HEX      := $(BUILD)/origami_board.hex

HOST_CFLAGS := -std=c11 -O1 -g -Wall -Wextra -Werror -Wconversion -Wno-sign-conversion
HOST_CHECK  := $(BUILD)/host_check
GUARD_CHECK := $(BUILD)/guard_check
SIMAVR_CFLAGS ?= -I/usr/include/simavr
SIMAVR_LIBS   ?= -lsimavr
SIM_BOARD   := $(BUILD)/sim_board

.PHONY: all size flash host-check guard-check sim-board clean FORCE

all: $(HEX) size

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

$(ELF): $(OBJECTS)
	$(AVR_CC) $(LDFLAGS) -o $@ $^

# Objects depend on the flags actually used, so `make MUXES=4` after `make` rebuilds rather than mix configs.
$(BUILD)/%.o: src/%.c $(BUILD)/flags | $(BUILD)
	$(AVR_CC) $(CFLAGS) -c -o $@ $<

$(BUILD)/flags: FORCE | $(BUILD)
	@echo '$(CFLAGS)' | cmp -s - $@ || echo '$(CFLAGS)' > $@

$(BUILD):
	mkdir -p $@

size: $(ELF)
	$(SIZE) --format=avr --mcu=$(MCU) $<

flash: $(HEX)
	avrdude -p m2560 -c wiring -P $(PORT) -b 115200 -D -U flash:w:$<:i

host-check: $(HOST_CHECK)

$(HOST_CHECK): test/host_check.c src/proto.c src/proto.h | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) $(HOST_SANITIZE) -Isrc -o $@ test/host_check.c src/proto.c

guard-check: $(GUARD_CHECK)

# config.h's defaults (12 heaters, 16 MHz) without the AVR toolchain's -D flags: the logic is the board's.
$(GUARD_CHECK): test/guard_check.c src/heater_guard.c src/heater_guard.h src/proto.c src/proto.h src/config.h \
                | $(BUILD)
	$(HOST_CC) $(HOST_CFLAGS) $(HOST_SANITIZE) -Isrc -o $@ test/guard_check.c src/heater_guard.c src/proto.c

sim-board: $(SIM_BOARD)

$(SIM_BOARD): test/sim_board.c | $(BUILD)
	$(HOST_CC) -std=c11 -O2 -Wall -Wextra -Werror $(SIMAVR_CFLAGS) -o $@ $< $(SIMAVR_LIBS)

clean:
	rm -rf $(BUILD)

-include $(OBJECTS:.o=.d)
