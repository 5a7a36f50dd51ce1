"""The site: beacon map and everything a fix needs, one JSON file on the board and the desktop.

Schema (all lengths in mm, angles in degrees; see README "Site file"):
  {"name": str, "network": 0..255,
   "beacons": [{"id": 1..254, "x_mm": n, "y_mm": n, "z_mm": n}, ...],      # 3 or more
   "plane_z_mm": n | null,        # where the tag is expected (z down from the ceiling)
   "fix_height": bool,            # solve in 2.5-D with z = plane_z_mm (robots keep z constant)
   "beam_half_angle_deg": 0 < a < 90,
   "capture": {"n_samples", "ts_us", "t0_us", "window", "bin", "step", "min_snr_db",
               "refine": one of usloc.dsp.REFINE, "phase_offset", "edge_fraction",
               "phase_min_snr_db"},
   "environment": {"temp_c", "rh"},
   "calibration": {"scale", "offset_mm", "beacon_offset_mm": {"<id>": mm},
                   "beacon_phase_offset": {"<id>": samples}},   # added to capture.phase_offset
   "grid": [{"name": str, "x_mm": n, "y_mm": n}, ...]}
Every field but "beacons" has a default (the paper's). Unknown fields are errors: a typo must not
silently fall back to a default."""
import json
import math

from . import coverage, dsp, ranging, track


class SiteError(ValueError):
    """A site file or dict that cannot be used; the message names the field. device/tag.py
    reads tag.json with the same helpers (fields, number, one_of), so its errors read alike."""


# the capture's defaults are the detector's (usloc.dsp) and the ranging's (usloc.ranging)
CAPTURE_DEFAULTS = {"n_samples": dsp.DEFAULT_N_SAMPLES, "ts_us": ranging.TS_US,
                    "t0_us": ranging.T0_US, "window": dsp.DEFAULT_WINDOW, "bin": dsp.DEFAULT_BIN,
                    "step": dsp.DEFAULT_STEP, "min_snr_db": dsp.DEFAULT_MIN_SNR_DB,
                    "refine": dsp.DEFAULT_REFINE, "phase_offset": dsp.DEFAULT_PHASE_OFFSET,
                    "edge_fraction": dsp.DEFAULT_EDGE_FRACTION,
                    "phase_min_snr_db": dsp.DEFAULT_PHASE_MIN_SNR_DB}
_TOP = ("name", "network", "beacons", "plane_z_mm", "fix_height", "beam_half_angle_deg",
        "capture", "environment", "calibration", "grid")


class Beacon:
    def __init__(self, id, x_mm, y_mm, z_mm):
        self.id = id
        self.x_mm = x_mm
        self.y_mm = y_mm
        self.z_mm = z_mm

    def xyz(self):
        return (self.x_mm, self.y_mm, self.z_mm)

    def __repr__(self):
        return "Beacon(%d, %g, %g, %g)" % (self.id, self.x_mm, self.y_mm, self.z_mm)


def number(where, v, lo=None, hi=None, integer=False):
    """v if it is a finite number (an int when integer) within lo..hi (None: unbounded), else
    SiteError "<where>: ..."."""
    if type(v) is bool or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        kind = "an integer" if integer else "a number"
        raise SiteError("%s: expected %s, got %r" % (where, kind, v))
    if v != v or v in (float("inf"), float("-inf")):
        raise SiteError("%s: must be finite, got %r" % (where, v))
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise SiteError("%s: %r is outside %s..%s" % (where, v, lo, hi))
    return v


def fields(where, d, defaults):
    """A JSON object's fields over a copy of defaults; SiteError "<where>: ..." when d is not an
    object or has a field that defaults lacks (a typo must not fall back to a default)."""
    if not isinstance(d, dict):
        raise SiteError("%s: expected an object, got %r" % (where, d))
    for k in d:
        if k not in defaults:
            raise SiteError("%s: unknown field %r (known: %s)" % (where, k,
                                                                 ", ".join(sorted(defaults))))
    out = dict(defaults)
    out.update(d)
    return out


def one_of(where, v, choices):
    """v if it is one of choices (a sequence of names), else SiteError "<where>: ..."."""
    if v not in choices:
        raise SiteError("%s: one of %s, got %r" % (where, ", ".join(choices), v))
    return v


class Site:
    """Everything a fix needs; from_dict, load or preset build one. Every field but beacons is a
    keyword: Site(beacons, name="paper", plane_z_mm=2720.0)."""

    def __init__(self, beacons, *, name="site", network=0, plane_z_mm=None, fix_height=False,
                 beam_half_angle_deg=coverage.HALF_ANGLE_DEG, capture=None,
                 temp_c=ranging.TEMP_C, rh=ranging.RH, scale=1.0, offset_mm=0.0,
                 beacon_offset_mm=None, grid=None, beacon_phase_offset=None):
        self.name = name
        self.network = network
        self.beacons = beacons
        self.plane_z_mm = plane_z_mm
        self.fix_height = fix_height
        self.beam_half_angle_deg = beam_half_angle_deg
        self.capture = dict(CAPTURE_DEFAULTS)
        self.capture.update(capture or {})
        self.temp_c = temp_c
        self.rh = rh
        self.calibration = {"scale": scale, "offset_mm": offset_mm,
                            "beacon_offset_mm": dict(beacon_offset_mm or {}),
                            "beacon_phase_offset": dict(beacon_phase_offset or {})}
        self.grid = grid or []
        self._by_id = {}
        for b in beacons:
            self._by_id[b.id] = b

    def beacon(self, beacon_id):
        """The Beacon with this id; SiteError if the site has none."""
        b = self._by_id.get(beacon_id)
        if b is None:
            raise SiteError("no beacon with id %r in site %r" % (beacon_id, self.name))
        return b

    def ids(self):
        return [b.id for b in self.beacons]

    def positions(self, ids=None):
        """[(x, y, z) mm] of the given beacon ids (all, in site order, when None)."""
        if ids is None:
            return [b.xyz() for b in self.beacons]
        return [self.beacon(i).xyz() for i in ids]

    def detector(self):
        """A usloc.dsp.Detector with this site's capture parameters (make it once: it holds the
        buffers)."""
        c = self.capture
        return dsp.Detector(c["n_samples"], c["window"], c["bin"], c["step"], c["refine"],
                            c["min_snr_db"], c["phase_offset"], c["edge_fraction"],
                            c["phase_min_snr_db"])

    def phase_offset(self, beacon_id):
        """The phase modes' shape constant for this beacon's transducer pair, samples: the
        capture's, plus the beacon's own calibrated difference (parts differ in resonance)."""
        return (self.capture["phase_offset"]
                + self.calibration["beacon_phase_offset"].get(beacon_id, 0.0))

    def tracks(self):
        """usloc.track.Tracks of every beacon around a new detector of this site, each track
        with its beacon's phase offset (make it once: it holds the buffers)."""
        return track.Tracks(self.detector(), self.ids(),
                            [int(math.floor(self.phase_offset(i) * 256 + 0.5))
                             for i in self.ids()])

    def distance_mm(self, beacon_id, index):
        """Range in mm to a beacon for an arrival at window start `index`: the site's speed of
        sound, capture timing and calibration (global scale/offset + the beacon's own offset)."""
        cal = self.calibration
        c = self.capture
        return ranging.distance_mm(index, self.temp_c, self.rh, c["t0_us"], c["ts_us"],
                                   cal["scale"],
                                   cal["offset_mm"] + cal["beacon_offset_mm"].get(beacon_id, 0.0))

    def to_dict(self):
        cal = self.calibration
        return {"name": self.name, "network": self.network,
                "beacons": [{"id": b.id, "x_mm": b.x_mm, "y_mm": b.y_mm, "z_mm": b.z_mm}
                            for b in self.beacons],
                "plane_z_mm": self.plane_z_mm, "fix_height": self.fix_height,
                "beam_half_angle_deg": self.beam_half_angle_deg, "capture": dict(self.capture),
                "environment": {"temp_c": self.temp_c, "rh": self.rh},
                "calibration": {"scale": cal["scale"], "offset_mm": cal["offset_mm"],
                                "beacon_offset_mm": _by_key(cal["beacon_offset_mm"]),
                                "beacon_phase_offset": _by_key(cal["beacon_phase_offset"])},
                "grid": [{"name": n, "x_mm": x, "y_mm": y} for n, x, y in self.grid]}


def _by_key(d):
    """{beacon id: v} -> {"<id>": v}, as a JSON object keys it."""
    return dict((str(k), v) for k, v in d.items())


def from_dict(d):
    """Validate a decoded site file; SiteError names the first bad field."""
    if not isinstance(d, dict):
        raise SiteError("site: expected a JSON object at the top level")
    for k in d:
        if k not in _TOP:
            raise SiteError("site: unknown field %r (known: %s)" % (k, ", ".join(_TOP)))
    beacons, seen = _beacons(d.get("beacons"))
    cap = _capture(d.get("capture", {}))
    env = fields("environment", d.get("environment", {}), {"temp_c": ranging.TEMP_C,
                                                          "rh": ranging.RH})
    cal = fields("calibration", d.get("calibration", {}), {"scale": 1.0, "offset_mm": 0.0,
                                                          "beacon_offset_mm": {},
                                                          "beacon_phase_offset": {}})
    offs = _per_beacon("calibration.beacon_offset_mm", cal["beacon_offset_mm"], seen, "mm")
    phase = _per_beacon("calibration.beacon_phase_offset", cal["beacon_phase_offset"], seen,
                        "samples")
    grid = _grid(d.get("grid", []))
    plane = d.get("plane_z_mm")
    fix_height = _fix_height(plane, d.get("fix_height", False))
    name = d.get("name", "site")
    if not isinstance(name, str):
        raise SiteError("name: expected a string")
    # keyword arguments are evaluated in order: the first bad field is the one reported
    return Site(beacons, name=name,
                network=number("network", d.get("network", 0), 0, 255, integer=True),
                plane_z_mm=plane, fix_height=fix_height,
                beam_half_angle_deg=number("beam_half_angle_deg",
                                           d.get("beam_half_angle_deg", coverage.HALF_ANGLE_DEG),
                                           0.1, 89.9),
                capture=cap, temp_c=number("environment.temp_c", env["temp_c"], -40.0, 80.0),
                rh=number("environment.rh", env["rh"], 0.0, 100.0),
                scale=number("calibration.scale", cal["scale"], 0.5, 2.0),
                offset_mm=number("calibration.offset_mm", cal["offset_mm"], -1000.0, 1000.0),
                beacon_offset_mm=offs, grid=grid, beacon_phase_offset=phase)


def _beacons(raw):
    """The site file's beacons -> ([Beacon], {id: True})."""
    if not isinstance(raw, list) or len(raw) < 3:
        raise SiteError("beacons: expected a list of 3 or more beacons")
    beacons = []
    seen = {}
    for i, b in enumerate(raw):
        where = "beacons[%d]" % i
        b = fields(where, b, {"id": None, "x_mm": None, "y_mm": None, "z_mm": 0.0})
        bid = number(where + ".id", b["id"], 1, 254, integer=True)
        if bid in seen:
            raise SiteError("%s.id: %d is used twice" % (where, bid))
        seen[bid] = True
        beacons.append(Beacon(bid, number(where + ".x_mm", b["x_mm"]),
                              number(where + ".y_mm", b["y_mm"]),
                              number(where + ".z_mm", b["z_mm"])))
    return beacons, seen


def _capture(d):
    """The site file's capture over CAPTURE_DEFAULTS, each field checked alone, then together."""
    cap = fields("capture", d, CAPTURE_DEFAULTS)
    number("capture.n_samples", cap["n_samples"], 2, dsp.MAX_SAMPLES, integer=True)
    number("capture.window", cap["window"], 2, dsp.MAX_WINDOW, integer=True)
    for k in ("bin", "step"):
        number("capture." + k, cap[k], 1, 1 << 16, integer=True)
    for k in ("ts_us", "t0_us"):
        number("capture." + k, cap[k], 0.0)
    number("capture.min_snr_db", cap["min_snr_db"], 0.0, dsp.MAX_SNR_DB)
    one_of("capture.refine", cap["refine"], dsp.REFINE)
    if cap["step"] > 1 and cap["refine"] != "none":
        raise SiteError("capture.refine: needs step 1 (with step %d only \"none\")" % cap["step"])
    number("capture.phase_offset", cap["phase_offset"], -1000.0, 1000.0)
    number("capture.edge_fraction", cap["edge_fraction"], 0.05, 0.95)
    number("capture.phase_min_snr_db", cap["phase_min_snr_db"], 0.0, dsp.MAX_SNR_DB)
    if cap["ts_us"] <= 0:
        raise SiteError("capture.ts_us: must be > 0")
    if cap["window"] >= cap["n_samples"]:
        raise SiteError("capture.window: must be shorter than n_samples")
    if not 0 < 2 * cap["bin"] < cap["window"]:
        raise SiteError("capture.bin: must lie between 0 and window/2")
    return cap


def _grid(raw):
    """The site file's grid -> [(name, x_mm, y_mm)]."""
    if not isinstance(raw, list):
        raise SiteError("grid: expected a list of points")
    grid = []
    for i, g in enumerate(raw):
        where = "grid[%d]" % i
        g = fields(where, g, {"name": None, "x_mm": None, "y_mm": None})
        if not isinstance(g["name"], str):
            raise SiteError(where + ".name: expected a string")
        grid.append((g["name"], number(where + ".x_mm", g["x_mm"]),
                     number(where + ".y_mm", g["y_mm"])))
    return grid


def _fix_height(plane, fix_height):
    """fix_height, checked against the plane it fixes z to (plane_z_mm, checked here too)."""
    if plane is not None:
        number("plane_z_mm", plane)
    if type(fix_height) is not bool:
        raise SiteError("fix_height: expected true or false")
    if fix_height and plane is None:
        raise SiteError("fix_height: needs plane_z_mm")
    return fix_height


def _per_beacon(where, d, seen, unit):
    """{beacon id: number} from a JSON object keyed by the ids as strings."""
    if not isinstance(d, dict):
        raise SiteError("%s: expected an object {\"<id>\": %s}" % (where, unit))
    out = {}
    for k, v in d.items():
        try:
            bid = int(k)
        except ValueError:
            bid = None
        if bid is None or str(bid) != k:  # "02" or " 2" would alias beacon 2
            raise SiteError("%s: key %r is not a beacon id" % (where, k))
        if bid not in seen:
            raise SiteError("%s: no beacon with id %d" % (where, bid))
        out[bid] = number(where + "." + k, v, -1000.0, 1000.0)
    return out


def period_us(capture):
    """One beacon's slot of a capture dict (Site.capture), us: trigger, t0 (radio latency + dead
    zone) to the first sample, then n_samples * ts of capture; the next trigger goes out when
    the capture ends."""
    return int(capture["t0_us"] + capture["n_samples"] * capture["ts_us"] + 0.5)


def load(path):
    """Read and validate a site file; SiteError (with the path) if it cannot be used."""
    try:
        with open(path) as f:
            text = f.read()
    except OSError as e:
        raise SiteError("site file %s: cannot read (%s)" % (path, e))
    try:
        d = json.loads(text)
    except ValueError as e:
        raise SiteError("site file %s: not valid JSON (%s)" % (path, e))
    try:
        return from_dict(d)
    except SiteError as e:
        raise SiteError("site file %s: %s" % (path, e))


def paper_grid():
    """The paper's measured points A0..E4: column letter A..E along x, row digit 0..4 along y."""
    return [("%s%d" % ("ABCDE"[c], r), -300.0 + 600.0 * c, -250.0 + 500.0 * r)
            for r in range(5) for c in range(5)]


def preset(name):
    """A built-in site: "paper" is Sukop et al. 2024's test setup (section 3)."""
    if name != "paper":
        raise SiteError("unknown site preset %r (presets: paper)" % (name,))
    return Site([Beacon(1, 0.0, 0.0, 0.0), Beacon(2, 1800.0, 0.0, 0.0),
                 Beacon(3, 900.0, 1500.0, 0.0)], name="paper", plane_z_mm=2720.0,
                grid=paper_grid())
