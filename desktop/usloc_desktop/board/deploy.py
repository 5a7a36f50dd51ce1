"""Deploy the tag application to a board: compile with mpy-cross for the board's own
architecture, copy with mpremote, start it.

On the board: lib/usloc/*.mpy (shared/usloc), lib/<module>.mpy (device/ but main.py),
main.py (source: the board runs it at boot), site.json (validated here first) and tag.json (the
tag's options). Paths are relative to the board's working directory: "/flash" on the STM32
boards, the board folder of a virtual board.

A board whose firmware has usloc and the tag frozen in (`make -C firmware boards`) gets only
site.json and tag.json: its sys.path is ['', '.frozen', '/flash', '/flash/lib'], so modules in
lib/ would never be imported, and files of the same names in its folder would shadow the frozen
ones (both are reported)."""
import ast
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

import usloc
from usloc import site as sitemod

from ..errors import InputError


def _device_dir():
    """The tag application's folder (device/*.py: top-level modules on the board). A wheel
    installs it as usloc_desktop/device (pyproject.toml maps device/ there); in a source checkout,
    which an editable install points at, it is the checkout's device/ beside desktop/."""
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # usloc_desktop
    installed = os.path.join(package, "device")
    if os.path.isdir(installed):
        return installed
    return os.path.join(os.path.dirname(os.path.dirname(package)), "device")


# the board's code, found where this Python imports it from (a wheel or a source checkout)
SHARED = os.path.dirname(os.path.abspath(usloc.__file__))  # the usloc package
DEVICE = _device_dir()

# sys.implementation._mpy: bits 0..7 the .mpy version, 8..9 its sub-version (viper and native code
# load only where both match), 10..13 the architecture (MicroPython py/persistentcode.h)
ARCHES = ("", "x86", "x64", "armv6", "armv6m", "armv7m", "armv7em", "armv7emsp", "armv7emdp",
          "xtensa", "xtensawin", "rv32imc", "rv64imc")


class DeployError(InputError):
    """The board at the port given cannot take the app (it does not answer, reports no
    architecture or another .mpy version), or a tool it needs is missing: exit 2 in the CLI."""


def tool(name):
    here = os.path.join(os.path.dirname(sys.executable), name)
    path = here if os.path.exists(here) else shutil.which(name)
    if not path:
        raise DeployError("%s is not installed (pip install %s)" % (name, name))
    return path


# mpremote's words when a board busy printing did not stop within its wait for the raw REPL (a
# loaded host, a tag mid-fix): asked again once, as a user would
NO_RAW_REPL = "could not enter raw repl"


def _run(what, argv, timeout, cwd=None, again=1):
    """subprocess.run with its failures (exit status, timeout) as DeployError."""
    try:
        r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    except subprocess.TimeoutExpired:
        raise DeployError("%s: no answer within %d s" % (what, timeout))
    if r.returncode and again and NO_RAW_REPL in r.stderr:
        return _run(what, argv, timeout, cwd, again - 1)
    if r.returncode:
        # mpremote prints what the board sent instead of the raw REPL's prompt on stdout
        said = "\n".join(x for x in (r.stderr.strip(), r.stdout.strip()[-300:]) if x)
        raise DeployError("%s: %s" % (what, said))
    return r.stdout


def mpremote(port, *args, timeout=60):
    """mpremote's output for `mpremote connect port ARGS`; DeployError when it fails."""
    return _run("mpremote " + " ".join(args[:2]), [tool("mpremote"), "connect", port] + list(args),
                timeout)


def board_arch(port):
    """The board's native architecture, .mpy version and sub-version, asked of the board."""
    out = mpremote(port, "exec", "import sys; print(getattr(sys.implementation, '_mpy', 0))")
    try:
        v = int(out.split()[-1])
    except (IndexError, ValueError):
        raise DeployError("the board did not report its .mpy version (got %r)" % out.strip()[-80:])
    arch = (v >> 10) & 0x0F
    return (ARCHES[arch] if arch < len(ARCHES) else ""), v & 0xFF, (v >> 8) & 3


# Run on the board: the tag modules importable from '.frozen' alone, then its folder's names.
_FROZEN_PROBE = """import os, sys
p = sys.path[:]
sys.path[:] = ['.frozen']
f = []
for m in ('usloc', 'tag'):
    try:
        __import__(m)
        f.append(m)
    except ImportError:
        pass
sys.path[:] = p
print(repr(f))
print(repr(sorted(os.listdir())))"""


def frozen_app(port):
    """(frozen, names): whether the board's firmware holds usloc and the tag app frozen
    (mpremote soft-resets first, so nothing is imported yet), and the names in its folder."""
    out = mpremote(port, "exec", _FROZEN_PROBE).strip().splitlines()
    try:
        frozen, names = ast.literal_eval(out[-2]), ast.literal_eval(out[-1])
    except (IndexError, ValueError, SyntaxError):
        raise DeployError("the board did not say which modules are frozen (got %r)"
                          % "\n".join(out)[-80:])
    return frozen == ["usloc", "tag"], names


def shadows(names):
    """Names in the board's folder that would be imported before the frozen modules."""
    app = {"usloc"} | {f[:-3] for f in os.listdir(DEVICE) if f.endswith(".py")} - {"main"}
    return [n for n in names if n.rsplit(".", 1)[0] in app]


def mpy_cross_version():
    """(version, sub-version) of the .mpy files mpy-cross emits (`--version`: "... mpy v6.3")."""
    out = _run("mpy-cross --version", [tool("mpy-cross"), "--version"], 30)
    m = re.search(r"mpy v(\d+)\.(\d+)", out)
    if not m:
        raise DeployError("mpy-cross --version: no .mpy version in %r" % out.strip())
    return int(m.group(1)), int(m.group(2))


def compile_all(stage, march):
    """mpy-cross every module into stage/lib; returns the list of files made."""
    made = []
    lib = os.path.join(stage, "lib")
    os.makedirs(os.path.join(lib, "usloc"), exist_ok=True)
    jobs = [(os.path.join(SHARED, f), os.path.join(lib, "usloc", f[:-3] + ".mpy"))
            for f in sorted(os.listdir(SHARED)) if f.endswith(".py")]
    jobs += [(os.path.join(DEVICE, f), os.path.join(lib, f[:-3] + ".mpy"))
             for f in sorted(os.listdir(DEVICE)) if f.endswith(".py") and f != "main.py"]
    for src, dst in jobs:
        name = os.path.join(os.path.basename(os.path.dirname(src)), os.path.basename(src))
        _run("mpy-cross " + name, [tool("mpy-cross"), "-march=" + march, "-o", dst, src], 60)
        made.append(dst)
    shutil.copy(os.path.join(DEVICE, "main.py"), os.path.join(stage, "main.py"))
    return made


def stage_files(stage, march, site, tag_options=None):
    """Everything the board gets, in the folder stage: the compiled modules (compile_all),
    main.py, site.json (the Site's dict) and tag.json (tag_options + the site file's name)."""
    compile_all(stage, march)
    write_config(stage, site, tag_options)
    return site


def write_config(stage, site, tag_options):
    """site.json (the Site's dict) and tag.json (tag_options + the site file's name) in stage."""
    with open(os.path.join(stage, "site.json"), "w") as f:
        json.dump(site.to_dict(), f)
    with open(os.path.join(stage, "tag.json"), "w") as f:
        json.dump(dict(tag_options or {}, site="site.json"), f)


def start_app(port):
    """Soft-reset from the friendly REPL: the board reboots and runs main.py (a virtual board
    emulates the same). It only writes (another handle may be reading the port). One Ctrl-C,
    as mpremote sends: a second one landing while the first one's traceback prints kills the
    unix port ("FATAL: uncaught NLR"); what follows it waits in the REPL's input."""
    import serial

    with serial.Serial(port, 115200, timeout=1) as s:
        s.write(b"\r\x03\x02\r\x04")  # stop what runs, out of a raw REPL, soft reset
        s.flush()


def deploy(port, site=None, march=None, tag_options=None, start=True, log=print):
    """Compile, copy and (start=True) run the tag app on the board at port; returns the Site.
    site: a usloc.site.Site, a site file's path, or None (the paper's setup). A board with
    the app frozen in its firmware gets site.json and tag.json only."""
    if not isinstance(site, sitemod.Site):  # bad input first, before the board is asked
        site = sitemod.load(site) if site else sitemod.preset("paper")
    if os.path.exists(port):  # a device path relative to here: the copies run in a stage folder
        port = os.path.abspath(port)
    frozen, names = frozen_app(port)
    if frozen:
        deploy_config(port, site, tag_options, names, log)
    else:
        deploy_modules(port, site, march or native_march(port), tag_options, log)
    if start:
        start_app(port)
    return site


def deploy_config(port, site, tag_options, names, log):
    """site.json and tag.json to a board whose firmware has the app frozen."""
    with tempfile.TemporaryDirectory() as stage:
        write_config(stage, site, tag_options)
        log("deploy: usloc and the tag are frozen in the board's firmware; copying site.json "
            "and tag.json to %s" % port)
        _run("mpremote fs cp", [tool("mpremote"), "connect", port, "fs", "cp", "site.json",
                                "tag.json", ":."], 120, cwd=stage)
    hiding = shadows(names)
    if hiding:
        log("deploy: warning: %s in the board's folder shadow the frozen modules (the board "
            "runs them instead): mpremote rm -r :%s" % (", ".join(hiding), " :".join(hiding)))
    if "lib" in names:
        log("deploy: lib/ on the board is not imported before the frozen modules; "
            "`mpremote rm -r :lib` frees its space")


def deploy_modules(port, site, march, tag_options, log):
    """The compiled modules, main.py, site.json and tag.json to the board."""
    with tempfile.TemporaryDirectory() as stage:
        stage_files(stage, march, site, tag_options)
        lib = os.path.join(stage, "lib")
        modules = len(os.listdir(lib)) - 1 + len(os.listdir(os.path.join(lib, "usloc")))
        log("deploy: %s modules compiled for %s; copying to %s" % (modules, march, port))
        _run("mpremote fs cp", [tool("mpremote"), "connect", port, "fs", "cp", "-r", "lib",
                                "main.py", "site.json", "tag.json", ":."], 120, cwd=stage)


def native_march(port):
    """The board's architecture for mpy-cross, once the board is known to load the .mpy
    version (and sub-version) that mpy-cross here emits."""
    march, major, sub = board_arch(port)
    if not march:
        raise DeployError("the board reports no native architecture; pass --march")
    emits = mpy_cross_version()
    if (major, sub) != emits:
        raise DeployError("the board loads .mpy v%d.%d, mpy-cross here emits v%d.%d"
                          % ((major, sub) + emits))
    return march
