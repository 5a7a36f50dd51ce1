#!/usr/bin/env python3
"""The README's `usloc drive` table: each row's path and speed driven once per seed (`usloc drive
--json`, two at a time: each is a virtual board), then one markdown row per path, every cell the
min-max over the seeds, and each seed's filter xy rms and period slips (what the README's
"target" column quotes). About 1.5 minutes for the six rows and seeds 1-5 on 2 cores.

    .venv/bin/python tools/drive_table.py                        # the README's table
    .venv/bin/python tools/drive_table.py --floor-mm 2           # its floor table
    .venv/bin/python tools/drive_table.py --seeds 6-10 --rows square:1.0,stop-and-go:2.0
"""
import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

# (label, path, speed m/s): the README's rows
ROWS = (("standing", "ellipse", 0.0), ("ellipse 0.5 m/s", "ellipse", 0.5),
        ("ellipse 1.0 m/s", "ellipse", 1.0), ("ellipse 2.0 m/s", "ellipse", 2.0),
        ("square 1.0 m/s", "square", 1.0), ("stop-and-go 2.0 m/s", "stop-and-go", 2.0))
# (header, `usloc drive --json` key, format): the README's columns
COLUMNS = (("filter xy rms", "xy_rms_mm", "%.1f"), ("p95", "xy_p95_mm", "%.1f"),
           ("max", "xy_max_mm", "%.1f"), ("z rms", "z_rms_mm", "%.2f"),
           ("slips", "period_slips", "%d"), ("withheld", "ambiguous_ranges", "%d"),
           ("gated", "gated_ranges", "%d"),
           ("restarts", "kf_restarts", "%d"), ("lsq xy rms", "lsq_xy_rms_mm", "%.1f"),
           ("lsq p95", "lsq_xy_p95_mm", "%.1f"), ("lsq z rms", "lsq_z_rms_mm", "%.2f"),
           ("lsq invalid", "lsq_invalid_fixes", "%d"),
           ("KF on lsq xy rms", "pkf_xy_rms_mm", "%.1f"))


def span(values, fmt):
    """min-max of values, each formatted; one value if both read the same."""
    lo, hi = fmt % min(values), fmt % max(values)
    return lo if lo == hi else "%s-%s" % (lo, hi)


def table(rows, results):
    """Markdown lines: the header, then per row (label, path, speed) its cells over the seeds in
    results[(path, speed)] ({seed: figures}) and each seed's xy rms and slips."""
    heads = " | ".join(h for h, _, _ in COLUMNS)
    out = ["| path, speed | %s | per seed: xy rms (slips) |" % heads,
           "|---" * (len(COLUMNS) + 2) + "|"]
    for label, path, speed in rows:
        by_seed = results[(path, speed)]
        figs = [by_seed[s] for s in sorted(by_seed)]
        cells = [span([f[k] for f in figs], fmt) for _, k, fmt in COLUMNS]
        seeds = ", ".join("%.2f (%d)" % (f["xy_rms_mm"], f["period_slips"]) for f in figs)
        out.append("| %s | %s | %s |" % (label, " | ".join(cells), seeds))
    return out


def seeds_arg(text):
    """'1-5' or '1,3,7' -> a list of seeds."""
    try:
        if "-" in text:
            lo, hi = (int(v) for v in text.split("-"))
            return list(range(lo, hi + 1))
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError("seeds: 'A-B' or 'A,B,...', got %r" % text)


def rows_arg(text):
    """'square:1.0,stop-and-go:2.0' -> rows (label, path, speed)."""
    out = []
    for item in text.split(","):
        path, _, speed = item.partition(":")
        try:
            v = float(speed)
        except ValueError:
            raise argparse.ArgumentTypeError("rows: PATH:SPEED,..., got %r" % item)
        out.append(("standing" if v == 0.0 else "%s %.1f m/s" % (path, v), path, v))
    return out


def drive(usloc, path, speed, seed, extra):
    cmd = [usloc, "drive", "--path", path, "--speed", repr(speed), "--seed", str(seed),
           "--json"] + extra
    run = subprocess.run(cmd, capture_output=True, text=True)
    if run.returncode:
        raise SystemExit("%s: exit %d: %s" % (" ".join(cmd), run.returncode, run.stderr.strip()))
    return json.loads(run.stdout)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seeds", type=seeds_arg, default=list(range(1, 6)),
                   help="'A-B' or 'A,B,...' (default 1-5)")
    p.add_argument("--rows", type=rows_arg, default=ROWS,
                   help="PATH:SPEED,... (default the README's six)")
    p.add_argument("--floor-mm", type=float, default=0.0, help="usloc drive --floor-mm")
    p.add_argument("--site", default="paper", help="usloc drive --site")
    p.add_argument("--jobs", type=int, default=2, help="drives at once (default 2)")
    args = p.parse_args(argv)
    usloc = os.path.join(os.path.dirname(sys.executable), "usloc")
    extra = ["--site", args.site, "--floor-mm", repr(args.floor_mm)]
    runs = [(path, speed, s) for s in args.seeds for _, path, speed in args.rows]
    with ThreadPoolExecutor(args.jobs) as pool:
        figs = list(pool.map(lambda r: drive(usloc, *r, extra), runs))
    results = {}
    for (path, speed, s), f in zip(runs, figs):
        results.setdefault((path, speed), {})[s] = f
    print("\n".join(table(args.rows, results)))


if __name__ == "__main__":
    main()
