"""The main job in the twin: a robot drives an ellipse through the paper setup's valid region
while the tag triggers the beacons in turn, one every 25.3 ms (the paper's per-beacon time: FFT
11.4 + sampling 10.7 + radio 0.2 + delay 3 ms), so a fix every 75.9 ms (13 Hz). Each frame is
rendered at where the robot is at its own trigger, so motion during a fix is in the data.

The ranging is the tag's own (device/tag.py): the calibrated site's usloc.dsp.Detector, each
beacon's period chosen by its usloc.track.Track across the drive (phase modes), one frame at a
time; the solve is the pipeline's (usloc: least squares, as usloc.solve)."""
import math

import numpy as np

BEACON_SLOT_S = 25.3e-3


def ellipse(site, speed_mm_s=300.0, margin=0.3):
    """t -> (x, y, z): an ellipse about the beacons' centroid, inside the triple coverage."""
    b = np.array(site.positions())
    cx, cy = b[:, 0].mean(), b[:, 1].mean()
    ax = margin * np.ptp(b[:, 0]) + 1e-9
    ay = margin * np.ptp(b[:, 1]) + 1e-9
    circ = math.pi * (3 * (ax + ay) - math.sqrt((3 * ax + ay) * (ax + 3 * ay)))  # Ramanujan
    w = 2 * math.pi * speed_mm_s / circ
    return lambda t: (cx + ax * math.cos(w * t), cy + ay * math.sin(w * t), site.plane_z_mm)


def fixes(world, site, pipeline, path, duration_s, stats=None):
    """Yields (t_s, truth (3,), fix (3,), ok) for each fix over duration_s of simulated time.
    stats (a dict, optional) counts "ranges", "locked": the ranges after which the beacon's
    track is locked (its period from the prediction), "settled": those on a sure period, and
    "off_period": the ok ones over half a 40 kHz period from the true distance (a slip; the
    world's truth, which the tag cannot know)."""
    ids = site.ids()
    tracks = site.tracks()
    half_mm = world.sound_mps / world.params["f_hz"] * 500.0  # half a period: c / f / 2, in mm
    stats = {} if stats is None else stats
    stats.update(ranges=0, locked=0, settled=0, off_period=0)
    t = 0.0
    while t < duration_s:
        d = np.zeros((1, len(ids)))
        ok = np.zeros((1, len(ids)), dtype=bool)
        for j, bid in enumerate(ids):
            tag = np.array(path(t + j * BEACON_SLOT_S))
            a = tracks.detect(bid, world.frame(bid, tag))
            trk = tracks.tracks[j]
            stats["ranges"] += 1
            stats["locked"] += bool(trk is not None and trk.locked)
            stats["settled"] += tracks.settled
            d[0, j], ok[0, j] = site.distance_mm(bid, a.index), a.ok
            true_mm = world.true_distance_mm(bid, tag)  # the world's truth
            stats["off_period"] += a.ok and abs(d[0, j] - true_mm) > half_mm
        t += len(ids) * BEACON_SLOT_S
        xyz, good = pipeline.locate(site, d, ok)
        yield t, np.array(path(t - BEACON_SLOT_S)), xyz[0], bool(good[0])
