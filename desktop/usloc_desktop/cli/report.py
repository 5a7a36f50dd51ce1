"""`usloc report FILE`: figures in the paper's manner and a table against its numbers."""
HELP = "PNG figures (paper Figs. 7, 10-17) and a table vs the paper from a campaign JSON"


def add_arguments(p):
    p.add_argument("file", help="campaign JSON (usloc campaign --json FILE)")
    p.add_argument("--out", metavar="DIR",
                   help="output folder (default: FILE without .json + _report)")


PIPELINES = ("paper", "usloc")


def check(camp, where):
    """UsageError naming the first field of a campaign JSON the report cannot use."""
    from .options import UsageError

    def bad(field, want):
        raise UsageError("%s: not a campaign JSON (%s: expected %s)" % (where, field, want))

    if not isinstance(camp, dict):
        bad("top level", "an object")
    beacons = camp.get("beacons", [])
    _check_beacons(beacons, bad)
    nb = _check_points(camp.get("points"), bad)
    if nb < 3:
        bad("points[0].paper.dist_std_mm", "3 or more beacons")
    if len(beacons) != nb:
        bad("beacons", "%d beacons, as the points' lists" % nb)
    _check_summary(camp.get("summary"), bad)
    _check_settled(camp, nb, bad)
    _check_cloud(camp.get("cloud_C1", {}), bad)


def _num(v):
    return type(v) in (int, float)


def _nums(v, n=None):
    return isinstance(v, list) and (n is None or len(v) == n) and all(_num(x) for x in v)


def _check_beacons(beacons, bad):
    if not isinstance(beacons, list) or not all(
            isinstance(b, dict) and type(b.get("id")) is int and _num(b.get("x_mm"))
            and _num(b.get("y_mm")) for b in beacons):
        bad("beacons", "a list of {id, x_mm, y_mm}")


def _check_points(pts, bad):
    """The points' count of beacons (the length of the first distance list), once every point
    is checked."""
    if not isinstance(pts, list) or not pts:
        bad("points", "a non-empty list")
    nb = None
    for i, p in enumerate(pts):
        nb = _check_point(p, "points[%d]" % i, nb, bad)
    return nb


def _check_point(p, f, nb, bad):
    if not isinstance(p, dict):
        bad(f, "an object")
    if not isinstance(p.get("name"), str):
        bad(f + ".name", "a string")
    for k in ("x_mm", "y_mm", "z_mm"):
        if not _num(p.get(k)):
            bad(f + "." + k, "a number")
    if type(p.get("valid")) is not bool:
        bad(f + ".valid", "true or false")
    for pl in PIPELINES:
        nb = _check_pipeline(p.get(pl), "%s.%s" % (f, pl), nb, bad)
    return nb


def _check_pipeline(r, f, nb, bad):
    """One pipeline's statistics at a point; nb: the beacons' count so far (None: not yet
    known, taken from this dist_std_mm)."""
    if not isinstance(r, dict):
        bad(f, "an object")
    if nb is None and isinstance(r.get("dist_std_mm"), list):
        nb = len(r["dist_std_mm"])
    for k in ("dist_std_mm", "dist_err_mm"):  # null: fewer than 2 arrivals from that beacon
        v = r.get(k)
        if not (isinstance(v, list) and len(v) == nb and all(x is None or _num(x) for x in v)):
            bad("%s.%s" % (f, k), "a list of numbers or nulls, one per beacon")
    if r.get("xyz_std_mm") is not None and not _nums(r["xyz_std_mm"], 3):
        bad(f + ".xyz_std_mm", "null or 3 numbers")
    return nb


def _check_summary(summ, bad):
    for pl in PIPELINES:
        if not _rms(summ.get(pl) if isinstance(summ, dict) else None):
            bad("summary.%s.rms_err_mm" % pl, "a number or null")


def _check_settled(camp, nb, bad):
    """usloc's figures over its settled fixes, which the report reads when every point has them
    (paper_figures.table): each a pipeline's statistics, and the summary's."""
    pts = camp["points"]
    if not all("settled" in p["usloc"] for p in pts):
        return
    for i, p in enumerate(pts):
        _check_pipeline(p["usloc"]["settled"], "points[%d].usloc.settled" % i, nb, bad)
    if not _rms(camp["summary"]["usloc"].get("settled")):
        bad("summary.usloc.settled.rms_err_mm", "a number or null")


def _rms(s):
    """s is an object with rms_err_mm, a number or null (the table reads it)."""
    return isinstance(s, dict) and "rms_err_mm" in s and (s["rms_err_mm"] is None
                                                          or _num(s["rms_err_mm"]))


def _check_cloud(cloud, bad):
    if not isinstance(cloud, dict) or not all(
            isinstance(v, list) and all(_nums(xy, 2) for xy in v) for v in cloud.values()):
        bad("cloud_C1", "{pipeline: [[x, y], ...]}")


def run(args):
    import json
    import os

    from . import options
    from ..report import figures, paper_figures
    from .options import UsageError

    try:
        with open(args.file) as f:
            camp = json.load(f)
    except (OSError, ValueError, RecursionError) as e:
        raise UsageError("%s: not a campaign JSON (%s)" % (args.file, str(e)[:100]))
    check(camp, args.file)
    out = args.out or (args.file[:-5] if args.file.endswith(".json") else args.file) + "_report"
    options.folder(out, "--out")
    beacons = [(b["id"], b["x_mm"], b["y_mm"]) for b in camp.get("beacons", [])]
    figures.coverage_circles(camp, beacons, os.path.join(out, "fig07_coverage.png"))
    labels = ["T%d" % b[0] for b in beacons]
    for pl in PIPELINES:
        figures.std_maps(camp, pl, "dist_std_mm", labels,
                         os.path.join(out, "fig10-12_dist_std_%s.png" % pl),
                         "Distance std [mm], %s pipeline" % pl)
        figures.std_maps(camp, pl, "xyz_std_mm", ["x", "y", "z"],
                         os.path.join(out, "fig13-16_xyz_std_%s.png" % pl),
                         "Coordinate std [mm], %s pipeline" % pl)
    camp.setdefault("cloud_C1", {})
    figures.cloud(camp, os.path.join(out, "fig17_cloud_C1.png"))
    md = paper_figures.markdown(camp)
    with open(os.path.join(out, "table.md"), "w") as f:
        f.write(md)
    print(md, end="")
    print("report: figures and table.md in %s" % out)
    return 0
