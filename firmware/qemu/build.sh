#!/usr/bin/env bash
# The emulated tag board's firmware: MicroPython's qemu port for mps2-an386 with the board
# folder board/ (BOARD_DIR, out of tree), the emucap user C module and the tag frozen in.
# The MicroPython tree is only read. Called by `make -C firmware m4` and by
# usloc_desktop.board.m4board (which builds it when the image is missing or older than its
# sources).
#
#   build.sh MICROPY_DIR OUT
#
# Into OUT/: firmware.elf (qemu-system-arm -machine mps2-an386 -kernel firmware.elf),
# firmware.map, build.log, mpy-cross/. Every error is one line "m4: ..." on stderr.
# Environment: BOARD_JOBS (make -j, default 2), CROSS (arm-none-eabi-).
set -euo pipefail

HERE=$(cd "$(dirname "$0")" && pwd)
unset MAKEFLAGS MFLAGS MAKELEVEL
CROSS=${CROSS:-arm-none-eabi-}
JOBS=${BOARD_JOBS:-2}

die() {
    echo "m4: $*" >&2
    exit 1
}

[ $# -eq 2 ] || die "usage: build.sh MICROPY_DIR OUT"
MP=$1
OUT=$2
GET_TREE="get one: git clone https://github.com/micropython/micropython (the qemu port needs no submodule) and pass MICROPY_DIR=<that clone>"
[ -d "$MP" ] || die "no MicroPython tree at MICROPY_DIR=$MP; $GET_TREE"
MP=$(cd "$MP" && pwd)
for f in py/mkrules.mk mpy-cross/Makefile ports/qemu/Makefile ports/qemu/mcu/arm/mps2.ld \
        lib/littlefs/lfs2.c tools/makemanifest.py; do
    [ -e "$MP/$f" ] || die "MICROPY_DIR=$MP is not a complete MicroPython tree: $f is missing; $GET_TREE"
done
command -v "${CROSS}gcc" >/dev/null || die "${CROSS}gcc not found (Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"

mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
MPY_CROSS=$OUT/mpy-cross/mpy-cross
if ! make -C "$MP/mpy-cross" BUILD="$OUT/mpy-cross" -j"$JOBS" >"$OUT/mpy-cross.log" 2>&1; then
    die "mpy-cross did not build (log: $OUT/mpy-cross.log): $(grep -m 1 -i 'error' "$OUT/mpy-cross.log" || tail -n 1 "$OUT/mpy-cross.log")"
fi
rm -f "$OUT/firmware.elf" "$OUT/firmware.map"
if ! make -C "$MP/ports/qemu" BOARD=USLOC_M4 BOARD_DIR="$HERE/board" BUILD="$OUT/mp" -j"$JOBS" \
        MICROPY_MPYCROSS="$MPY_CROSS" USER_C_MODULES="$HERE" CROSS_COMPILE="$CROSS" \
        >"$OUT/build.log" 2>&1; then
    die "the MicroPython build failed (log: $OUT/build.log): $(grep -m 1 -E 'error|overflowed|\*\*\*' "$OUT/build.log" || tail -n 1 "$OUT/build.log")"
fi
cp "$OUT/mp/firmware.map" "$OUT/firmware.map"
cp "$OUT/mp/firmware.elf" "$OUT/.firmware.elf.tmp"
mv "$OUT/.firmware.elf.tmp" "$OUT/firmware.elf"
"${CROSS}size" "$OUT/firmware.elf" | awk 'NR == 2 { printf "m4: firmware.elf text %d B, data %d B, bss %d B\n", $1, $2, $3 }'
