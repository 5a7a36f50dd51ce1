"""The paper's published numbers (section 4) and the same figures taken from a campaign."""


def _std(camp, pl, names, beacon):
    v = [p[pl]["dist_std_mm"][beacon] for p in camp["points"] if p["name"] in names]
    v = [x for x in v if x is not None]  # None: the beacon gave fewer than 2 arrivals there
    return (min(v), max(v)) if v else None


def _coord(camp, pl, axis):
    v = [p[pl]["xyz_std_mm"][axis] for p in camp["points"] if p["valid"] and p[pl]["xyz_std_mm"]]
    return (min(v), max(v)) if v else None


def _err(camp, pl):
    v = [abs(e) for p in camp["points"] if p["valid"] for e in p[pl]["dist_err_mm"]
         if e is not None]
    return (min(v), max(v)) if v else None


def _std_at(names, beacon):
    """The row function of the distance std of beacon (its index) at the points named."""
    return lambda c, pl: _std(c, pl, names, beacon)


# (label, paper's value as text, function of (campaign, pipeline) -> (lo, hi), a value or None)
ROWS = (
    ("dist std T1 at A0,A1,B0,B1", "2.13-2.49", _std_at(("A0", "A1", "B0", "B1"), 0)),
    ("dist std T2 at D0,D1,E0,E1", "2.48-3.66", _std_at(("D0", "D1", "E0", "E1"), 1)),
    ("dist std T3 at C3,C4", "3.45-3.98", _std_at(("C3", "C4"), 2)),
    ("dist std T1 at D2 (edge)", "6.99", _std_at(("D2",), 0)),
    ("dist std T3 at D0", "5.95", _std_at(("D0",), 2)),
    ("dist std T1 at E3 (outside)", "16.92", _std_at(("E3",), 0)),
    ("z std, valid points", "1.83-3.28", lambda c, pl: _coord(c, pl, 2)),
    ("x std, valid points", "6.49-14.69", lambda c, pl: _coord(c, pl, 0)),
    ("y std, valid points", "<= 10.87", lambda c, pl: _coord(c, pl, 1)),
    ("|dist error|, valid points", "6-21", lambda c, pl: _err(c, pl)),
    ("RMS 3-D error, valid points", "not measured", lambda c, pl: c["summary"][pl]["rms_err_mm"]),
)


def _fmt(v):
    if v is None:
        return "-"
    if isinstance(v, tuple):
        return "%.2f" % v[0] if abs(v[0] - v[1]) < 1e-9 else "%.2f-%.2f" % v
    return "%.2f" % v


def _settled(camp):
    """The campaign with usloc's figures over its settled fixes only (None: a campaign JSON
    without the settled figures)."""
    if not all("settled" in p.get("usloc", {}) for p in camp["points"]):
        return None
    pts = [dict(p, usloc=p["usloc"]["settled"]) for p in camp["points"]]
    summary = dict(camp["summary"], usloc=camp["summary"]["usloc"]["settled"])
    return dict(camp, points=pts, summary=summary)


def table(camp):
    """[(label, paper, twin paper pipeline, twin usloc pipeline, usloc settled fixes)] as
    strings (mm)."""
    sure = _settled(camp)
    return [(lab, paper, _fmt(f(camp, "paper")), _fmt(f(camp, "usloc")),
             _fmt(f(sure, "usloc")) if sure else "-") for lab, paper, f in ROWS]


def markdown(camp):
    lines = ["| figure (mm) | paper | twin, paper pipeline | twin, usloc pipeline "
             "| usloc, settled fixes |", "|---|---|---|---|---|"]
    lines += ["| %s | %s | %s | %s | %s |" % r for r in table(camp)]
    return "\n".join(lines) + "\n"
