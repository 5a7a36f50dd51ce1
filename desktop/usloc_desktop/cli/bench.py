"""`usloc bench`: every benchmark of the project in one run, printed as figures side by side.

Each provider in PROVIDERS is "module:function"; the function takes the parsed args and returns a
dict of figures (keys with units in their names). Providers are independent: one that fails
reports "<name>_error" and the others still run."""
import importlib
import json
import sys

HELP = "run the benchmarks (DSP on the MicroPython unix port, ...) and print the figures"

PROVIDERS = ("usloc_desktop.bench.dsp:run", "usloc_desktop.bench.twin:run",
             "usloc_desktop.bench.board:run", "usloc_desktop.bench.m4:run")


def add_arguments(p):
    p.add_argument("--json", action="store_true", help="print one JSON object (default: a table)")
    p.add_argument("--frames", type=int, default=20,
                   help="frames per DSP measurement (default 20)")


def run(args):
    from .options import finite

    finite(args.frames, "--frames", 1, 100000)
    out = {}
    for spec in PROVIDERS:
        mod_name, fn_name = spec.split(":")
        print("bench: %s ..." % mod_name, file=sys.stderr)
        try:
            out.update(getattr(importlib.import_module(mod_name), fn_name)(args))
        except Exception as e:  # keep the other figures; the failure is itself a figure
            name = "bench_" + mod_name.rsplit(".", 1)[-1] + "_error"
            out[name] = "%s: %s" % (type(e).__name__, e)
    if args.json:
        print(json.dumps(out, indent=1, sort_keys=True))
    else:
        for k in sorted(out):
            print("%-36s %s" % (k, out[k]))
    return 1 if any(k.endswith("_error") for k in out) else 0
