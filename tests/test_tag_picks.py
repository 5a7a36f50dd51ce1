"""device/tag.py on CPython with scripted frames (the twin's, test_faults._Scripted): a range
whose 40 kHz period the filter's prediction picks within P/6 of the boundary between two periods
is withheld (`ambiguous` in the record, not in the least-squares fix) but fused; withheld ranges
lose no beacon and start no scan."""
import functools
import math
import sys

import pytest

from test_faults import _Scripted
from usloc import ranging, records
from usloc import site as sitemod
from usloc_desktop.board import stream

WARM = 30  # fixes standing before the jump: the filter running and sure
AFTER = 8  # fixes standing after it
PAPER = sitemod.preset("paper")
PERIOD_MM = ranging.speed_of_sound(PAPER.temp_c, PAPER.rh) * 25.0e-3  # one 40 kHz period (25 us)


@functools.lru_cache(maxsize=None)
def _site():
    """The paper's site calibrated in the twin, as `usloc monitor` and `usloc drive` deploy it:
    phase mode, so each beacon's period is picked (the preset's edge mode has none to pick)."""
    from usloc_desktop.analysis import calibration, pipelines
    from usloc_desktop.twin.world import World

    pl = pipelines.usloc()
    cal = calibration.calibrate(World(PAPER, seed=2), PAPER, pl, repeats=10)
    return calibration.apply(PAPER, cal, pl)


@pytest.fixture
def tag(monkeypatch):
    from conftest import ROOT
    from usloc import _mp

    monkeypatch.setitem(sys.modules, "micropython", _mp.micropython)
    monkeypatch.syspath_prepend(ROOT + "/device")
    import tag

    return tag


def _along(here, b, mm):
    """here moved mm further from b along the line from b: its range to b mm longer."""
    d = math.dist(here, b)
    return tuple(h + (h - c) * mm / d for h, c in zip(here, b))


def _run(tag, jumps, fixes=WARM + 3 + AFTER, watch=None):
    """A tag standing at one place; jumps {fix: (beacon, mm)}: that fix's frame of that beacon
    rendered as if its range were mm longer; watch(t) after each fix. Returns the fix records,
    the $USKF records by seq, and the warnings' messages."""
    from usloc_desktop.twin.world import World

    site = _site()
    world = World(PAPER, seed=31)
    here = (100.0, -200.0, site.plane_z_mm)
    real = {b.id: bytes(world.frame(b.id, here)) for b in site.beacons}
    frames = {b.id: [real[b.id]] * fixes for b in site.beacons}
    for k, (bid, mm) in jumps.items():
        frames[bid][k] = bytes(world.frame(bid, _along(here, site.beacon(bid).xyz(), mm)))
    out = bytearray()

    class Out:
        def write(self, b):
            out.extend(bytes(b))

    t = tag.Tag(site, _Scripted(frames, sitemod.period_us(site.capture)), Out(),
                dict(tag.DEFAULTS), records.Encoder())
    for _ in range(fixes):
        t.fix()
        if watch:
            watch(t)
    recs = stream.StreamParser().feed(bytes(out))
    fix = [r for r in recs if r["type"] == "fix"]
    kf = {r["seq"]: r for r in recs if r["type"] == "filtered"}
    warnings = [r["message"] for r in recs if r["type"] == "notice" and r["level"] == "WARN"]
    return fix, kf, warnings


def _reason(fix, bid):
    return next(b["reason"] for b in fix["beacons"] if b["id"] == bid)


def test_an_ambiguous_pick_is_withheld_and_fused(tag):
    # beacon 2's range once 0.3-0.95 of a period longer than the standing filter predicts: near
    # the middle of that sweep the pick point falls within P/6 of a period boundary
    seen = {}
    for frac in (0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.7, 0.8, 0.95):
        fix, kf, warnings = _run(tag, {WARM: (2, frac * PERIOD_MM)})
        assert all(f["valid"] for f in fix[4:WARM]), frac  # the warm-up: every fix valid
        jump = fix[WARM]
        why = _reason(jump, 2)
        seen[frac] = why
        assert why in ("ok", "ambiguous"), (frac, why)
        if why == "ambiguous":
            # heard and fused (3 ranges used, none gated), not reported: the paper site's three
            # beacons leave the least-squares fix too few
            assert [b["distance_mm"] for b in jump["beacons"] if b["id"] == 2] == [None]
            assert (jump["valid"], jump["reason"]) == (False, "count"), frac
            q = kf[jump["seq"]]
            assert (q["state"], q["used"], q["gated"]) == (1, 3, 0), (frac, q)
        # no beacon left out, no scan: every fix after it valid, beacon 2 reported
        assert all(f["valid"] and _reason(f, 2) == "ok" for f in fix[WARM + 1:]), frac
        assert warnings == [], warnings
    assert "ambiguous" in seen.values() and "ok" in seen.values(), seen


def test_withheld_ranges_in_fixes_in_a_row_start_no_scan(tag):
    # two invalid fixes in a row are a lost track (tag.SCAN_AFTER_INVALID), but not when each is
    # invalid only for a range withheld: its beacon answered. The next fix's beacons are chosen
    # around the filter's position then (the last valid fix's would lag a moving robot)
    assert tag.SCAN_AFTER_INVALID == 2
    jumps = {WARM: (2, 0.6 * PERIOD_MM), WARM + 1: (3, 0.6 * PERIOD_MM),
             WARM + 2: (1, 0.6 * PERIOD_MM)}
    around = []  # after each fix: (the position choose works from, the filter's)
    fix, kf, warnings = _run(tag, jumps, watch=lambda t: around.append(
        (list(t.last), list(t.flt.x[:3]))))
    withheld = [_reason(fix[k], bid) == "ambiguous" for k, (bid, _) in sorted(jumps.items())]
    assert withheld.count(True) >= 2 and withheld[:2] == [True, True], withheld
    assert warnings == [], warnings
    for k in (WARM, WARM + 1):
        assert around[k][0] == around[k][1] != around[k - 1][0], (k, around[k - 1:k + 1])
    assert around[WARM - 1][0] == pytest.approx([fix[WARM - 1][a] for a in ("x_mm", "y_mm",
                                                                            "z_mm")], abs=1e-5)
    # and it is valid again
    k = max(jumps) + 1
    assert fix[k]["valid"] and [f["valid"] for f in fix[k:]] == [True] * len(fix[k:])
