"""Bench provider: the twin's speed and the paper campaign's headline figures.

twin_realtime_factor = frames * 25.3 ms / wall: the tag's own time for every trigger the
campaign renders (the grid's and the calibration's; no survey, the campaign's default; 25.3 ms a
beacon trigger, the paper's timing) over the wall time to render and process them here (one
process; numpy may use more than one core for its few matrix products); the least wall time of
3 runs, the one least slowed by other work on the machine.
twin_usloc_settled_*: the usloc figures over the fixes of settled ranges only (usloc.track)."""
import time

from usloc.site import preset

from ..analysis import campaign
from ..analysis.demo import BEACON_SLOT_S


def run(args):
    site = preset("paper")
    repeats = 100
    wall = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        res = campaign.run(site, repeats=repeats, seed=0)
        wall = min(wall, time.perf_counter() - t)
    frames = res["world"]["frames_rendered"]
    out = {"twin_realtime_factor": round(frames * BEACON_SLOT_S / wall, 1),
           "twin_campaign_wall_s": round(wall, 3), "twin_campaign_frames": frames}
    summ = res["summary"]
    for name, s in (("paper", summ["paper"]), ("usloc", summ["usloc"]),
                    ("usloc_settled", summ["usloc"]["settled"])):
        for k in ("dist_std_mm_min", "dist_std_mm_max", "x_std_mm_max", "y_std_mm_max",
                  "z_std_mm_max", "rms_err_mm"):
            out["twin_%s_%s" % (name, k)] = None if s[k] is None else round(s[k], 2)
    out["twin_usloc_settled_fix_ok_frac"] = round(summ["usloc"]["settled"]["fix_ok_frac"], 3)
    return out
