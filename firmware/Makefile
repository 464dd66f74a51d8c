# poise firmware for the ATmega328P (Arduino UNO, 16 MHz): plain C on avr-libc, no Arduino core.
#
#   make            firmware ELF + HEX (build/poise.elf) and the simavr harness (build/poise-simavr)
#   make firmware   only the AVR part (needs gcc-avr, avr-libc, binutils-avr)
#   make harness    only the host harness (needs gcc, libsimavr-dev, libelf-dev, pkg-config)
#   make gains      regenerate generated/gains.h with poise (the committed copy was made so)
#   make size       flash/RAM use
#   make flash PORT=/dev/ttyACM0   upload with avrdude (real hardware; not used in CI)
#
# BUILD=dir puts the outputs elsewhere (the tests build into a temporary directory).
# CALIB_DIR=dir takes calib.h from dir (poise firmware build --calib writes one there) instead
# of generated/calib.h (the identity); LOOP_HZ=500 sets the default loop rate (config.h);
# BOOT_STANDALONE=1 starts in standalone mode (a board without a host).
#
# The application layer (APP below: start-up and main loop, frame dispatch, the two sample
# sources, the shared estimator/controller step, arming) is one concept per file but one unit
# for the compiler: its objects are compiled with -flto and optimised together at the link, so
# the split costs no calls and no register saves (as one main.c it was inlined into main(),
# which avr-gcc lets use the call-saved registers without saving them). The drivers and filters
# are compiled as separate units without LTO, so the steps the firmware times are unchanged.

MCU     ?= atmega328p
F_CPU   ?= 16000000UL
BUILD   ?= build
PORT    ?= /dev/ttyACM0

AVR_CC      ?= avr-gcc
AVR_OBJCOPY ?= avr-objcopy
AVR_SIZE    ?= avr-size
HOST_CC     ?= cc
PKG_CONFIG  ?= pkg-config

CALIB_DIR ?= generated
SRCS    := $(wildcard src/*.c)
APP     := main commands host_sensor standalone control_step arming
APP_OBJS := $(APP:%=$(BUILD)/obj/%.o)
LIB_OBJS := $(patsubst src/%.c,$(BUILD)/obj/%.o,$(filter-out $(APP:%=src/%.c),$(SRCS)))
HDRS    := $(wildcard src/*.h) generated/gains.h $(CALIB_DIR)/calib.h
WERROR  ?= -Werror
DEFS    := $(if $(LOOP_HZ),-DPOISE_LOOP_HZ=$(LOOP_HZ)) \
           $(if $(BOOT_STANDALONE),-DPOISE_BOOT_STANDALONE=$(BOOT_STANDALONE))
CFLAGS  := -mmcu=$(MCU) -DF_CPU=$(F_CPU) $(DEFS) -Os -std=gnu11 -Wall -Wextra $(WERROR) \
           -ffunction-sections -fdata-sections -Isrc -I$(CALIB_DIR) -Igenerated
LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections
LDLIBS  := -lm

SIMAVR_CFLAGS := $(shell $(PKG_CONFIG) --cflags simavr 2>/dev/null || echo -I/usr/include/simavr)
SIMAVR_LIBS   := $(shell $(PKG_CONFIG) --libs simavr 2>/dev/null || echo -lsimavr) -lelf

.PHONY: all firmware harness gains size flash clean FORCE

all: firmware harness

firmware: $(BUILD)/poise.elf $(BUILD)/poise.hex

harness: $(BUILD)/poise-simavr $(BUILD)/libpoise-fil.so

$(BUILD):
	mkdir -p $(BUILD)

# the build options, rewritten only when they change: switching calibration or rate rebuilds
OPTS := CALIB_DIR=$(CALIB_DIR) LOOP_HZ=$(LOOP_HZ) BOOT_STANDALONE=$(BOOT_STANDALONE)
$(BUILD)/options: FORCE | $(BUILD)
	@echo '$(OPTS)' | cmp -s - $@ || echo '$(OPTS)' > $@

$(BUILD)/obj: | $(BUILD)
	mkdir -p $@

$(APP_OBJS): LTO := -flto -flto-partition=one
$(BUILD)/obj/%.o: src/%.c $(HDRS) $(BUILD)/options | $(BUILD)/obj
	$(AVR_CC) $(CFLAGS) $(LTO) -c -o $@ $<

$(BUILD)/poise.elf: $(APP_OBJS) $(LIB_OBJS)
	$(AVR_CC) $(CFLAGS) -flto -flto-partition=one $(LDFLAGS) -o $@ $^ $(LDLIBS)

$(BUILD)/poise.hex: $(BUILD)/poise.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

$(BUILD)/poise-simavr: sim/harness.c | $(BUILD)
	$(HOST_CC) -O2 -std=gnu11 -Wall -Wextra $(SIMAVR_CFLAGS) -o $@ $< $(SIMAVR_LIBS)

# Firmware in the loop: the ELF on simavr with I2C models of the two IMUs, encoder edges and
# the PWM read back, driven in lock step by poise.hardware.fil (ctypes).
$(BUILD)/libpoise-fil.so: sim/fil.c sim/peripherals.c sim/peripherals.h | $(BUILD)
	$(HOST_CC) -O2 -std=gnu11 -Wall -Wextra -fPIC -shared $(SIMAVR_CFLAGS) -o $@ sim/fil.c \
		sim/peripherals.c $(SIMAVR_LIBS)

# The committed generated/gains.h was written by exactly this command (poise design lqr,
# thesis preset, Bryson's rule, discrete LQR at the preset's 10 ms).
gains:
	poise design lqr --plant thesis --no-capture --header generated/gains.h

size: $(BUILD)/poise.elf
	$(AVR_SIZE) --mcu=$(MCU) -C $< 2>/dev/null || $(AVR_SIZE) $<

flash: $(BUILD)/poise.hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

clean:
	rm -rf $(BUILD)
