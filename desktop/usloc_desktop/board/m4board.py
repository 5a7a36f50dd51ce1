"""The emulated tag board: MicroPython's qemu port built for a Cortex-M4F (firmware/qemu: hard
float, float32, the NUCLEO_G474RE's heap, usloc and the tag frozen in, a RAM filesystem) under
`qemu-system-arm -machine mps2-an386 -icount shift=3`.

Its console is QEMU's pseudo-terminal (`device`: for mpremote, `usloc deploy`, `usloc monitor`,
pyserial, as a board's USB port); its second UART is a TCP connection to the world server,
which reads each trigger request there and answers with the frame, as for the unix-port board
(device/hw_virtual.py's framing). The firmware itself handles soft resets and runs main.py at
each, so nothing sits between QEMU and the host.

Time: -icount shift=3 makes every instruction 2^3 = 8 ns of emulated time, 125 M instructions
an emulated second: a 170 MHz Cortex-M4 at ~1.36 cycles an instruction (flash wait states,
loads, branches). shift=2 (250 MIPS) would be a 1-cycle-an-instruction M4 at 250 MHz, faster
than either tag MCU. The board's ticks_us is that emulated time (SysTick), less the time the
emulated UART takes to carry a frame past the capture's end (firmware/qemu/emucap)."""
import os
import re
import shutil
import subprocess
import threading

from ..errors import InputError

ICOUNT_SHIFT = 3
MIPS = 1000 // (1 << ICOUNT_SHIFT)  # 125 M instructions an emulated second
MACHINE = "mps2-an386"

_PACKAGE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # usloc_desktop
ROOT = os.path.dirname(os.path.dirname(_PACKAGE))  # the source checkout
FIRMWARE = os.path.join(ROOT, "firmware")
GET_TREE = ("git clone https://github.com/micropython/micropython and set MICROPY_DIR to it "
            "(firmware/README.md, 'The emulated tag')")


class M4Error(InputError):
    """No qemu-system-arm, no MicroPython tree, or a build or start that failed: one line."""


def micropython_dir():
    """MICROPY_DIR, else ../shared/third_party/micropython beside the repository."""
    d = os.environ.get("MICROPY_DIR") or os.path.join(os.path.dirname(ROOT), "shared",
                                                      "third_party", "micropython")
    return os.path.abspath(d)


def build_dir():
    """USLOC_FIRMWARE_BUILD/m4 if set (kept between runs), else firmware/build/m4."""
    base = os.environ.get("USLOC_FIRMWARE_BUILD") or os.path.join(FIRMWARE, "build")
    return os.path.join(os.path.abspath(base), "m4")


def qemu():
    path = shutil.which("qemu-system-arm")
    if not path:
        raise M4Error("qemu-system-arm is not installed (Debian: apt-get install qemu-system-arm)")
    return path


def _sources():
    """Every file the image is made of, in this checkout."""
    roots = [os.path.join(FIRMWARE, "qemu"), os.path.join(ROOT, "shared", "usloc"),
             os.path.join(ROOT, "device")]
    files = [os.path.join(FIRMWARE, "manifest.py")]
    for r in roots:
        for d, _, names in os.walk(r):
            files += [os.path.join(d, n) for n in names if not n.endswith(".pyc")]
    return files


def stale(elf):
    """True if elf is missing or older than any of its sources."""
    if not os.path.exists(elf):
        return True
    t = os.path.getmtime(elf)
    return any(os.path.getmtime(f) > t for f in _sources())


def ensure_image(out=None, log=None):
    """The emulated board's firmware.elf, built (firmware/qemu/build.sh, ~1 min on 2 cores)
    when missing or older than its sources."""
    out = out or build_dir()
    elf = os.path.join(out, "firmware.elf")
    if not stale(elf):
        return elf
    mp = micropython_dir()
    if not os.path.isfile(os.path.join(mp, "ports", "qemu", "Makefile")):
        raise M4Error("no MicroPython tree at %s: %s" % (mp, GET_TREE))
    if log:
        log("m4: building the emulated board's firmware into %s (about a minute)" % out)
    p = subprocess.run([os.path.join(FIRMWARE, "qemu", "build.sh"), mp, out],
                       capture_output=True, text=True)
    if p.returncode:
        raise M4Error((p.stderr.strip().splitlines() or ["m4: the build failed"])[-1])
    return elf


class M4Board:
    """qemu-system-arm running elf; `device` is its console's pseudo-terminal once started.
    world: "host:port" of the world server its second UART connects to (None: no world)."""

    def __init__(self, elf, world=None, link=None):
        self.elf = elf
        self.world = world
        self.link = link  # optional stable path: a symlink to the pseudo-terminal
        self.proc = None
        self.device = None
        self.lines = []  # what QEMU printed

    def argv(self):
        world = ["-serial", "tcp:%s,reconnect=1" % self.world] if self.world else []
        return [qemu(), "-machine", MACHINE, "-display", "none", "-monitor", "null",
                "-semihosting", "-icount", "shift=%d" % ICOUNT_SHIFT, "-serial", "pty"] + world + [
                "-kernel", self.elf]

    def start(self, timeout=20):
        self.proc = subprocess.Popen(self.argv(), stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        found = threading.Event()
        threading.Thread(target=self._read, args=(found,), daemon=True).start()
        if not found.wait(timeout) or self.device is None:
            self.close()
            raise M4Error("qemu-system-arm did not open its console: %s"
                          % (" ".join(self.lines)[-200:] or "no output"))
        if self.link:
            tmp = self.link + ".new"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.device, tmp)
            os.replace(tmp, self.link)
        return self

    def _read(self, found):
        for line in self.proc.stdout:
            self.lines.append(line.strip())
            m = re.search(r"char device redirected to (/dev/pts/\d+) \(label serial0\)", line)
            if m:
                self.device = m.group(1)
                found.set()
        found.set()  # QEMU ended

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.link and os.path.islink(self.link):
            os.unlink(self.link)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.close()


def launch(site, seed=0, silent=(), trajectory=None, physics=None, keep_log=True, link=None,
           log=None, build=None):
    """A world server for site (the twin's World) and the emulated board connected to it (its
    image built into build, default build_dir(), when needed)."""
    from ..twin.world import World
    from .world_server import Trajectory, WorldServer

    elf = ensure_image(build, log=log)
    qemu()
    server = WorldServer(site, World(site, seed=seed, **(physics or {})),
                         trajectory or Trajectory.around(site), silent=silent, keep_log=keep_log)
    try:
        board = M4Board(elf, world=server.address, link=link).start()
    except Exception:
        server.close()
        raise
    return board, server

