# make -C firmware          beacon ELF + BIN, adccap objects for both tag targets, sizes
# make -C firmware host     host test programs (system gcc) into build/host/
# make -C firmware boards   the tag firmware: MicroPython + adccap + frozen usloc, for BOARDS,
#                           into build/boards/<BOARD>/ (boards.sh; needs a MicroPython tree)
# make -C firmware m4       the emulated tag (MicroPython's qemu port for a Cortex-M4F, frozen
#                           usloc) into build/m4/firmware.elf (qemu/build.sh; needs the tree)
# make -C firmware cmsis-check   adccap's register layers against ST's headers in that tree
# Variables: BEACON_ID (1..254), BEACON_NETWORK (0..255), BUILD (output directory),
# MICROPY_DIR (a MicroPython source tree; default ../shared/third_party/micropython beside the
# repository), BOARDS (default NUCLEO_G474RE PYBV11), BOARD_JOBS (make -j per board, default 2).

BEACON_ID ?= 1
BEACON_NETWORK ?= 0
BUILD ?= build

CROSS ?= arm-none-eabi-
WARN := -Wall -Wextra -Werror -Wconversion -Wshadow
ARM_CPU := -mcpu=cortex-m4 -mthumb
# The tag boards run MicroPython with the hard-float ABI; the beacon uses no floats.
ARM_HF := $(ARM_CPU) -mfloat-abi=hard -mfpu=fpv4-sp-d16
ARM_CFLAGS := -std=c11 -Os -ffreestanding -ffunction-sections -fdata-sections $(WARN)

BEACON_SRC := $(addprefix beacon/,startup.c main.c board.c burst.c nrf24.c protocol.c)
BEACON_OBJ := $(BEACON_SRC:%.c=$(BUILD)/arm/%.o)
BEACON_ELF := $(BUILD)/beacon.elf

ADCCAP_TARGETS := g4 f4
ADCCAP_OBJ := $(foreach t,$(ADCCAP_TARGETS),$(BUILD)/adccap-$(t)/adccap_core.o $(BUILD)/adccap-$(t)/adccap_$(t).o)

HOST_CC ?= gcc
HOST_CFLAGS := -std=c11 -O1 -g $(WARN) -Ibeacon -Iadccap -Iqemu/emucap
HOST_TESTS := test_protocol test_trigger test_nrf24 test_burst test_board test_adccap_core test_adccap_regs \
              test_emucap_core
HOST_BIN := $(HOST_TESTS:%=$(BUILD)/host/%)

.PHONY: all beacon adccap host boards m4 cmsis-check clean FORCE
all: beacon adccap

beacon: $(BEACON_ELF:.elf=.bin)
	$(CROSS)size $(BEACON_ELF)
	@$(CROSS)size $(BEACON_ELF) | awk 'NR == 2 { printf "beacon: flash %d B, RAM %d B static + stack\n", $$1 + $$2, $$2 + $$3 }'

adccap: $(ADCCAP_OBJ)
	$(CROSS)size $(ADCCAP_OBJ)

# The beacon's identity as a stamp file the objects depend on: rewritten only when BEACON_ID or
# BEACON_NETWORK differ from the last build in this tree, so `make BEACON_ID=2` after a build
# of beacon 1 recompiles and relinks (and switching back does too).
BEACON_STAMP := $(BUILD)/arm/beacon-ident
BEACON_IDENT := BEACON_ID=$(BEACON_ID) BEACON_NETWORK=$(BEACON_NETWORK)

$(BEACON_STAMP): FORCE
	@mkdir -p $(@D)
	@if [ "$$(cat $@ 2>/dev/null)" != "$(BEACON_IDENT)" ]; then echo "$(BEACON_IDENT)" > $@; fi

FORCE:

$(BUILD)/arm/beacon/%.o: beacon/%.c $(wildcard beacon/*.h) $(BEACON_STAMP)
	@mkdir -p $(@D)
	$(CROSS)gcc $(ARM_CPU) -mfloat-abi=soft $(ARM_CFLAGS) \
		-DBEACON_ID=$(BEACON_ID) -DBEACON_NETWORK=$(BEACON_NETWORK) -c $< -o $@

$(BEACON_ELF): $(BEACON_OBJ) beacon/f303.ld
	$(CROSS)gcc $(ARM_CPU) -mfloat-abi=soft -nostdlib -T beacon/f303.ld -Wl,--gc-sections \
		-Wl,-Map=$(@:.elf=.map) $(BEACON_OBJ) -lgcc -o $@

%.bin: %.elf
	$(CROSS)objcopy -O binary $< $@

$(BUILD)/adccap-%/adccap_core.o: adccap/adccap_core.c $(wildcard adccap/*.h)
	@mkdir -p $(@D)
	$(CROSS)gcc $(ARM_HF) $(ARM_CFLAGS) -c $< -o $@

$(BUILD)/adccap-g4/adccap_g4.o: adccap/adccap_g4.c $(wildcard adccap/*.h)
	@mkdir -p $(@D)
	$(CROSS)gcc $(ARM_HF) $(ARM_CFLAGS) -c $< -o $@

$(BUILD)/adccap-f4/adccap_f4.o: adccap/adccap_f4.c $(wildcard adccap/*.h)
	@mkdir -p $(@D)
	$(CROSS)gcc $(ARM_HF) $(ARM_CFLAGS) -c $< -o $@

host: $(HOST_BIN)

$(BUILD)/host/test_protocol: tests/test_protocol.c beacon/protocol.c
$(BUILD)/host/test_trigger: tests/test_trigger.c beacon/protocol.c
$(BUILD)/host/test_nrf24: tests/test_nrf24.c beacon/nrf24.c
$(BUILD)/host/test_burst: tests/test_burst.c beacon/burst.c
$(BUILD)/host/test_board: tests/test_board.c tests/fake_periph.c beacon/board.c
$(BUILD)/host/test_adccap_core: tests/test_adccap_core.c adccap/adccap_core.c
$(BUILD)/host/test_emucap_core: tests/test_emucap_core.c qemu/emucap/emucap_core.c
$(BUILD)/host/test_adccap_regs: tests/test_adccap_regs.c tests/fake_periph.c adccap/adccap_core.c \
		adccap/adccap_g4.c adccap/adccap_f4.c

# The register layers see fake register blocks instead of the peripherals' addresses.
$(BUILD)/host/test_adccap_regs: HOST_CFLAGS += -include tests/fake_periph.h \
	'-DADCCAP_PERIPH(type, addr)=((type *)fake_periph(addr))' '-DADCCAP_POLL_HOOK()=fake_tick()'

$(BUILD)/host/test_board: HOST_CFLAGS += -include tests/fake_periph.h \
	'-DF303_PERIPH(type, addr)=((type *)fake_periph(addr))'

$(HOST_BIN): $(wildcard beacon/*.h adccap/*.h qemu/emucap/*.h tests/*.h)
	@mkdir -p $(@D)
	$(HOST_CC) $(HOST_CFLAGS) $(filter %.c,$^) -o $@

# The tag firmware. Not part of `all`: it needs a MicroPython tree and takes minutes a board.
MICROPY_DIR ?= $(abspath $(CURDIR)/../../shared/third_party/micropython)
BOARDS ?= NUCLEO_G474RE PYBV11
BOARD_JOBS ?= 2

boards:
	@BOARD_JOBS=$(BOARD_JOBS) CROSS=$(CROSS) bash boards.sh "$(MICROPY_DIR)" "$(BUILD)/boards" $(BOARDS)

# The emulated tag (qemu port, mps2-an386 Cortex-M4F) into $(BUILD)/m4/firmware.elf: qemu/build.sh.
m4:
	@BOARD_JOBS=$(BOARD_JOBS) CROSS=$(CROSS) bash qemu/build.sh "$(MICROPY_DIR)" "$(abspath $(BUILD))/m4"

# The checks of adccap_cmsis_<series>.c, which the port build also compiles: here with the
# project's warnings, against the CMSIS device headers and LL drivers of MICROPY_DIR's stm32lib.
ADCCAP_DIR ?= adccap
CMSIS_MCU_g4 := STM32G474xx
CMSIS_MCU_f4 := STM32F405xx
ST_INC = -isystem $(MICROPY_DIR)/lib/CMSIS_6/CMSIS/Core/Include \
	-isystem $(MICROPY_DIR)/lib/stm32lib/CMSIS/STM32$(1)xx/Include \
	-isystem $(MICROPY_DIR)/lib/stm32lib/STM32$(1)xx_HAL_Driver/Inc

cmsis-check:
	@test -e "$(MICROPY_DIR)/lib/stm32lib/CMSIS/STM32G4xx/Include/stm32g4xx.h" -a \
		-e "$(MICROPY_DIR)/lib/stm32lib/CMSIS/STM32F4xx/Include/stm32f4xx.h" || \
		{ echo "cmsis-check: no ST headers under MICROPY_DIR=$(MICROPY_DIR)/lib/stm32lib (a MicroPython tree with its stm32 submodules)" >&2; exit 1; }
	$(CROSS)gcc $(ARM_HF) $(ARM_CFLAGS) -fsyntax-only -D$(CMSIS_MCU_g4) $(call ST_INC,G4) \
		-I$(ADCCAP_DIR) $(ADCCAP_DIR)/adccap_cmsis_g4.c
	$(CROSS)gcc $(ARM_HF) $(ARM_CFLAGS) -fsyntax-only -D$(CMSIS_MCU_f4) $(call ST_INC,F4) \
		-I$(ADCCAP_DIR) $(ADCCAP_DIR)/adccap_cmsis_f4.c
	@echo "cmsis-check: adccap_g4.h and adccap_f4.h agree with ST's headers"

clean:
	rm -rf $(BUILD)
