# The firmware of the manip arm (docs/firmware.md): one portable core (core/), the
# simulated arm of the sim builds (sim/), and three targets:
#   host           the core with the machine's gcc: build/host/manip-fw-host (the device
#                  behind a pseudo-terminal) and build/host/libmanipfw.so (the codec, for tests)
#   stm32f405      the real firmware for an STM32F405 board: build/stm32f405/manip-fw.{elf,bin}
#   stm32f405-sim  the same chip support with the simulated arm in place of the motors, for
#                  qemu-system-arm -M netduinoplus2: build/stm32f405-sim/manip-fw-sim.elf
# `make` builds every target whose compiler is here and says which it skipped.

CORE := core/cobs.c core/crc16.c core/protocol.c core/pid.c core/device.c core/link.c
# the simulated arm's dynamics: the parameter file's, or a mismatched arm's (firmware_device)
PLANT_MODEL ?= generated/plant_model.c
SIM := sim/plant.c $(PLANT_MODEL)
# the device's configuration (manip_config.h): the parameter file's, or another robot's
# (manip.arm.core builds a library per parameter file in a folder of its own)
CONFIG_DIR ?= generated
INCLUDES := -Icore -Isim -I$(CONFIG_DIR) -Igenerated -Ihal
WARNINGS := -Wall -Wextra -Werror -Wshadow -Wdouble-promotion -Wno-unused-parameter

HOST_CC ?= gcc
# no errno from the maths: a square root is one instruction on the chip, not a library call
MATHS := -fno-math-errno
HOST_CFLAGS := -std=c11 -O2 $(MATHS) $(WARNINGS) $(INCLUDES)

ARM_CC ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
ARM_OBJCOPY ?= arm-none-eabi-objcopy
ARM_CFLAGS := -std=c11 -O2 -g $(MATHS) $(WARNINGS) $(INCLUDES) -Itargets/stm32f405 \
	-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16 -fsingle-precision-constant \
	-ffunction-sections -fdata-sections -fno-common
ARM_LDFLAGS = -Ttargets/stm32f405/stm32f405.ld -Wl,--gc-sections -nostartfiles --specs=nano.specs \
	--specs=nosys.specs -Wl,-Map=$(basename $@).map
CHIP := targets/stm32f405/startup.c targets/stm32f405/chip.c targets/stm32f405/firmware.c

HOST_OUT ?= build/host
REAL_OUT := build/stm32f405
SIM_OUT := build/stm32f405-sim
HEADERS := $(wildcard core/*.h sim/*.h generated/*.h $(CONFIG_DIR)/*.h hal/*.h targets/stm32f405/*.h)

.PHONY: all host host-device host-library stm32f405 stm32f405-sim size clean

all: host
	@if command -v $(ARM_CC) >/dev/null 2>&1; then $(MAKE) --no-print-directory stm32f405 stm32f405-sim; \
	else echo "firmware: $(ARM_CC) not found: the STM32 targets are skipped (sh scripts/ensure-firmware-tools.sh installs it)"; fi

host: $(HOST_OUT)/manip-fw-host $(HOST_OUT)/libmanipfw.so
host-device: $(HOST_OUT)/manip-fw-host
host-library: $(HOST_OUT)/libmanipfw.so

$(HOST_OUT)/manip-fw-host: $(CORE) $(SIM) targets/host/main.c $(HEADERS)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) -o $@ $(CORE) $(SIM) targets/host/main.c -lm

$(HOST_OUT)/libmanipfw.so: $(CORE) targets/host/api.c $(HEADERS)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) -shared -fPIC -o $@ $(CORE) targets/host/api.c -lm

stm32f405: $(REAL_OUT)/manip-fw.elf
stm32f405-sim: $(SIM_OUT)/manip-fw-sim.elf

$(REAL_OUT)/manip-fw.elf: $(CORE) $(CHIP) targets/stm32f405/motors.c targets/stm32f405/stm32f405.ld $(HEADERS)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) $(ARM_LDFLAGS) -o $@ $(CORE) $(CHIP) targets/stm32f405/motors.c -lm
	$(ARM_OBJCOPY) -O binary $@ $(@:.elf=.bin)
	$(ARM_SIZE) $@

$(SIM_OUT)/manip-fw-sim.elf: $(CORE) $(SIM) $(CHIP) targets/stm32f405-sim/motors_sim.c targets/stm32f405/stm32f405.ld $(HEADERS)
	@mkdir -p $(@D)
	$(ARM_CC) $(ARM_CFLAGS) -DMANIP_SIMULATED_ARM $(ARM_LDFLAGS) -o $@ $(CORE) $(SIM) $(CHIP) \
		targets/stm32f405-sim/motors_sim.c -lm
	$(ARM_SIZE) $@

size: stm32f405 stm32f405-sim
	$(ARM_SIZE) $(REAL_OUT)/manip-fw.elf $(SIM_OUT)/manip-fw-sim.elf

clean:
	rm -rf build
