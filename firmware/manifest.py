# The usloc tag firmware's frozen modules (a MicroPython manifest: `make -C firmware boards`
# passes it as the stm32 port's FROZEN_MANIFEST). mpy-cross compiles them and the port freezes
# the bytecode into flash: the board imports them from flash, with no .py or .mpy file on its
# filesystem and their code not in RAM.
#
# Whole folders, no list of files: a module added to shared/usloc or device/ is frozen too.
#
# The port's usual set (include("$(PORT_DIR)/boards/manifest.py"): asyncio, dht, onewire) is
# left out: the tag uses none of them, and NUCLEO_G474RE's 352 KiB firmware region does not
# hold them beside usloc (`mpremote mip install asyncio` puts one on the filesystem).
#
# package() and freeze() come from MicroPython's tools/manifestfile.py, which runs this file.
# ruff: noqa: F821

# shared/usloc -> the usloc package (usloc/dsp.py, ...).
package("usloc", base_path="../shared")

# device/ -> top-level modules: tag, hw_board, nrf24, hw_virtual (the unix port's; never
# imported on a board) and main.py, which the board runs at boot (a frozen main.py is found
# before one on the filesystem).
freeze("../device")
