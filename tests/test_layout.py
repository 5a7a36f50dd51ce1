"""The project's shape, checked from the source: no import circles, the desktop's rooms depend
one way, the board package imports only what MicroPython has, nobody reaches into another
module's private names, and ruff (pyproject.toml) finds nothing."""
import ast
import functools
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# folders whose files import each other by their path below the folder (device/ files are
# top-level modules on the board: `import tag`)
DEVICE = os.path.join(ROOT, "device") + os.sep
TREES = (os.path.join(ROOT, "shared"), os.path.join(ROOT, "desktop"), DEVICE)
# room -> the rooms it may import (itself always)
ROOMS = {"cli": {"analysis", "board", "report", "ros", "twin", "bench", "errors"},
         "bench": {"analysis", "board", "twin", "errors"},
         "analysis": {"twin", "errors"}, "board": {"twin", "errors"},
         "report": {"errors"}, "ros": {"errors"}, "twin": {"errors"}, "errors": set()}
# what the board code may import besides itself: MicroPython's own modules
BOARD_STDLIB = {"math", "array", "struct", "json", "micropython", "gc", "sys", "os", "time",
                "_uslocdsp"}  # the tag firmware's optional C kernels (firmware/dspc)
DEVICE_STDLIB = {"machine", "socket", "adccap", "emuradio"}


def modules():
    """{dotted name: path} of every project module."""
    out = {}
    for top in TREES:
        for d, _, files in os.walk(top):
            for f in files:
                if f.endswith(".py"):
                    rel = os.path.relpath(os.path.join(d, f), top)[:-3].split(os.sep)
                    if rel[-1] == "__init__":
                        rel = rel[:-1]
                    out[".".join(rel)] = os.path.join(d, f)
    return out


MODULES = modules()


def _package(name, path):
    return name if path.endswith("__init__.py") else name.rpartition(".")[0]


@functools.lru_cache(maxsize=None)  # asked again for every import a file makes
def imports(name, path):
    """[(imported project module, names taken from it, line)] of every import in the file,
    module-level or inside functions (a lazy import is still a dependency)."""
    tree = ast.parse(open(path).read(), path)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, (), node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = _package(name, path).split(".")
                pkg = pkg[:len(pkg) - node.level + 1]
                base = ".".join(pkg + ([base] if base else []))
            for a in node.names:
                sub = base + "." + a.name
                if sub in MODULES:
                    out.append((sub, (), node.lineno))
                else:
                    out.append((base, (a.name,), node.lineno))
    return [(m, names, line) for m, names, line in out if m in MODULES]


def graph():
    return {name: sorted({m for m, _, _ in imports(name, path) if m != name})
            for name, path in MODULES.items()}


def test_no_import_circles():
    g = graph()
    # the graph is read: relative, package and in-function imports all count
    assert "usloc.dsp" in g["usloc.site"] and "usloc.site" in g["tag"]
    assert "usloc_desktop.cli.options" in g["usloc_desktop.cli.campaign"]
    state, stack, cycles = {}, [], []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in g[n]:
            if state.get(m) == 1:
                cycles.append(stack[stack.index(m):] + [m])
            elif m not in state:
                visit(m)
        stack.pop()
        state[n] = 2

    for n in sorted(g):
        if n not in state:
            visit(n)
    assert cycles == [], "import circles: " + "; ".join(" -> ".join(c) for c in cycles)


def _room(name):
    parts = name.split(".")
    return parts[1] if parts[0] == "usloc_desktop" and len(parts) > 1 else None


def test_desktop_rooms_depend_one_way():
    bad = []
    for name, deps in graph().items():
        room = _room(name)
        if room is None:
            continue
        for m in deps:
            other = _room(m)
            if other is not None and other != room and other not in ROOMS[room]:
                bad.append("%s imports %s" % (name, m))
    assert bad == [], "\n".join(bad)


def test_board_code_imports_only_board_modules():
    """shared/usloc and device/ import MicroPython's modules and each other, nothing of the
    desktop's."""
    bad = []
    for name, path in MODULES.items():
        device = path.startswith(DEVICE)
        if not (device or name.split(".")[0] == "usloc"):
            continue
        tree = ast.parse(open(path).read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                tops = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level:
                tops = [node.module.split(".")[0]]
            else:
                continue
            for t in tops:
                if t in BOARD_STDLIB or t == "usloc":
                    continue
                if device and (t in DEVICE_STDLIB or MODULES.get(t, "").startswith(DEVICE)):
                    continue
                bad.append("%s:%d imports %s" % (os.path.relpath(path, ROOT), node.lineno, t))
    assert bad == [], "\n".join(bad)


@functools.lru_cache(maxsize=None)  # asked again for every module attribute a file reads
def module_aliases(name, path, top_level_only=False):
    """{local name: project module} bound by the file's imports of whole modules
    (`import usloc.site`, `from usloc import site as site_mod`, `from . import world`)."""
    out = {}
    tree = ast.parse(open(path).read(), path)
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in MODULES:
                    out[a.asname or a.name.split(".")[0]] = a.name if a.asname else \
                        a.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom):
            for a in node.names:
                for m, names, line in imports(name, path):
                    if line == node.lineno and not names and m.rpartition(".")[2] == a.name:
                        out[a.asname or a.name] = m
    return out


def test_no_reach_into_private_names():
    """No `from module import _name` of another project module, no `module._name`, and no
    module reached through another module's imports (`calibration.site_mod`)."""
    bad = []
    for name, path in MODULES.items():
        for m, names, line in imports(name, path):
            bad += ["%s:%d from %s import %s" % (name, line, m, n) for n in names
                    if n.startswith("_") and not n.startswith("__") and m != name]
        aliases = module_aliases(name, path)
        for node in ast.walk(ast.parse(open(path).read(), path)):
            if not (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)):
                continue
            target = aliases.get(node.value.id)
            if target is None or target == name:
                continue
            if node.attr.startswith("_") and not node.attr.startswith("__"):
                bad.append("%s:%d %s.%s" % (name, node.lineno, node.value.id, node.attr))
            elif target + "." + node.attr not in MODULES and \
                    node.attr in module_aliases(target, MODULES[target], top_level_only=True):
                bad.append("%s:%d %s.%s: a module %s imported" % (name, node.lineno,
                                                                 node.value.id, node.attr, target))
    assert bad == [], "\n".join(bad)


def test_ruff_is_clean():
    try:
        r = subprocess.run([sys.executable, "-m", "ruff", "check", "--output-format", "concise",
                            ROOT], capture_output=True, text=True, cwd=ROOT, timeout=120)
    except FileNotFoundError:
        pytest.fail("ruff is not installed: pip install -e '.[dev]'")
    if "No module named ruff" in r.stderr:
        pytest.fail("ruff is not installed: pip install -e '.[dev]'")
    assert r.returncode == 0, r.stdout[-3000:]
