# The usloc tag on an emulated Cortex-M4F: MicroPython's qemu port, out of tree
# (make -C <micropython>/ports/qemu BOARD_DIR=<this folder>; firmware/qemu/build.sh does it).
# QEMU machine mps2-an386 (Cortex-M4 with FPv4-SP), as the tag's STM32G474 and STM32F405:
# hard float, single-precision floats, the default object representation, and the
# NUCLEO_G474RE build's heap (116 976 B from its linker script: firmware/README.md).
QEMU_ARCH = arm
QEMU_MACHINE = mps2-an386

CFLAGS += -mthumb -mcpu=cortex-m4 -mfloat-abi=hard -mfpu=fpv4-sp-d16
CFLAGS += -DQEMU_SOC_MPS2
CFLAGS += -DMICROPY_HW_MCU_NAME='"Cortex-M4F"'
CFLAGS += -include $(BOARD_DIR)/mpconfigboard.h

LDSCRIPT = mcu/arm/mps2.ld
SRC_BOARD_O = shared/runtime/gchelper_native.o shared/runtime/gchelper_thumb2.o

MPY_CROSS_FLAGS += -march=armv7emsp
MICROPY_FLOAT_IMPL = float
SUPPORTS_HARDWARE_FP_SINGLE = 1

MICROPY_HEAP_SIZE = 116976
MICROPY_STACK_SIZE = 8192

# littlefs on a RAM disk (firmware/qemu/emucap: ramdisk), mounted at / by _boot.py
MICROPY_VFS_LFS2 = 1

# the console read through a ring the VM hook fills (Ctrl-C while Python runs)
LDFLAGS += --wrap=uart_rx_chr --wrap=uart_rx_any
# the board's clock less the emulated link's excess over each capture (emucap/modemucap.c)
LDFLAGS += --wrap=ticks_us --wrap=ticks_ms

FROZEN_MANIFEST = $(BOARD_DIR)/manifest.py
