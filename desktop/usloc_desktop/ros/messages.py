"""The tag's records as ROS 2 messages: `Translator.feed(record)` -> [Message], each a topic, a
type ("pkg/Name", usloc_desktop.ros.msgdefs), the message as a dict the CDR encoder takes, its
header stamp and the time it was received (ns). Positions in the site's map frame (REP-103:
metres, z up; usloc_desktop.ros.frames). Spec: README "Use it from ROS 2".

A fix is written once its $USKF (same seq) has come, or the next fix has: per fix the
diagnostic, one Range per beacon triggered and, while the range filter runs, the pose. The
beacons (markers and their frames) go out with the first fix and again every STATIC_EVERY_S."""
import collections
import math

import numpy as np

from .frames import TagClock, record_point_m, records_to_map

MAP = "map"
POSE = "/usloc/pose"
BEACONS = "/usloc/beacons"
DIAGNOSTICS = "/diagnostics"
TF_STATIC = "/tf_static"
TRACK = "/usloc/track"  # the live view's track of the filter (usloc monitor --foxglove)
TYPES = {POSE: "geometry_msgs/PoseWithCovarianceStamped",
         BEACONS: "visualization_msgs/MarkerArray", DIAGNOSTICS: "diagnostic_msgs/DiagnosticArray",
         TF_STATIC: "tf2_msgs/TFMessage", TRACK: "visualization_msgs/Marker"}
RANGE = "sensor_msgs/Range"
ORIENTATION_VAR_RAD2 = 1e6  # the tag measures no orientation: its variance "unknown"
STATIC_EVERY_S = 1.0
TRACK_POINTS = 300
CONE_SEGMENTS = 32
# a beacon frame's x axis is its beam (Range measures along x): down, a turn of +90 deg about y
BEAM_DOWN = {"x": 0.0, "y": math.sqrt(0.5), "z": 0.0, "w": math.sqrt(0.5)}
OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
SPHERE, LINE_STRIP, TEXT, TRIANGLES = 2, 4, 9, 11  # visualization_msgs/Marker types
ULTRASOUND = 0  # sensor_msgs/Range radiation_type
BLUE, WHITE, RED = (0.1, 0.3, 0.9, 1.0), (1.0, 1.0, 1.0, 1.0), (0.9, 0.2, 0.1, 1.0)  # r, g, b, a

Message = collections.namedtuple("Message", "topic type msg stamp_ns log_ns")


def range_topic(beacon_id):
    return "/usloc/range/beacon_%d" % beacon_id  # a ROS name's token cannot start with a digit


def beacon_frame(beacon_id):
    return "usloc_beacon_%d" % beacon_id


def topics(site, live=False):
    """{topic: type} of everything a Translator of this site writes."""
    out = {t: k for t, k in TYPES.items() if live or t != TRACK}
    for b in site.beacons:
        out[range_topic(b.id)] = RANGE
    return out


def header(ns, frame=MAP):
    return {"stamp": {"sec": ns // 1000000000, "nanosec": ns % 1000000000}, "frame_id": frame}


def _point(p):
    return {"x": p[0], "y": p[1], "z": p[2]}


def beacon_map_m(site, b):
    """A beacon's position in the map frame, metres (the site file's are always ceiling mm)."""
    return tuple(v / 1e3 for v in site.to_map(b.x_mm, b.y_mm, b.z_mm))


class Translator:
    def __init__(self, site, live=False):
        self.site = site
        self.clock = TagClock()
        self.pending = None
        self.static_ns = None
        self.track = collections.deque(maxlen=TRACK_POINTS) if live else None

    def feed(self, rec):
        if rec["type"] == "fix":
            out = self.close()
            self.pending = rec
            return out
        if rec["type"] == "filtered" and self.pending and rec["seq"] == self.pending["seq"]:
            fix, self.pending = self.pending, None
            return self._fix(fix, rec)
        return []

    def close(self):
        """The fix still waiting for its $USKF, written without it."""
        fix, self.pending = self.pending, None
        return self._fix(fix, None) if fix else []

    def _fix(self, fix, flt):
        rx_ns = int(round(fix["rx_time"] * 1e9))
        t_ns = self.clock.ns(fix["t_ms"] * 1000, fix["rx_time"])
        out = []
        if self.static_ns is None or rx_ns - self.static_ns >= STATIC_EVERY_S * 1e9:
            self.static_ns = rx_ns
            out += [Message(TF_STATIC, TYPES[TF_STATIC], self.frames(t_ns), t_ns, rx_ns),
                    Message(BEACONS, TYPES[BEACONS], self.beacons(t_ns), t_ns, rx_ns)]
        out.append(Message(DIAGNOSTICS, TYPES[DIAGNOSTICS], self.diagnostic(fix, flt, t_ns),
                           t_ns, rx_ns))
        for b in fix["beacons"]:
            out.append(Message(range_topic(b["id"]), RANGE, self.range(b, t_ns), t_ns, rx_ns))
        if flt is not None and flt["running"]:
            e_ns = self.clock.ns(flt["epoch_us"], flt.get("rx_time", fix["rx_time"]))
            pose = self.pose(flt, e_ns)
            out.append(Message(POSE, TYPES[POSE], pose, e_ns, rx_ns))
            if self.track is not None:
                self.track.append(pose["pose"]["pose"]["position"])
                out.append(Message(TRACK, TYPES[TRACK], self.track_marker(e_ns), e_ns, rx_ns))
        return out

    def pose(self, flt, ns):
        """The range filter's state ($USKF): position in the map frame, covariance from its
        sigmas and x-y correlation turned into the map frame (R P R^T), m^2; orientation
        unknown."""
        sx, sy, sz, r = flt["sx_mm"], flt["sy_mm"], flt["sz_mm"], flt["rxy"]
        p = np.array([[sx * sx, r * sx * sy, 0.0], [r * sx * sy, sy * sy, 0.0],
                      [0.0, 0.0, sz * sz]])
        rot = records_to_map(self.site)
        cov = np.zeros((6, 6))
        cov[:3, :3] = rot @ p @ rot.T / 1e6
        cov[3, 3] = cov[4, 4] = cov[5, 5] = ORIENTATION_VAR_RAD2
        pos = record_point_m(self.site, flt["x_mm"], flt["y_mm"], flt["z_mm"])
        return {"header": header(ns), "pose": {"pose": {"position": _point(pos),
                                                         "orientation": {"w": 1.0}},
                                               "covariance": [float(v) for v in cov.ravel()]}}

    def range(self, b, ns):
        """One beacon's range of a fix along its beam (its frame's x), m; REP-117: +inf when
        no arrival stood out (low_snr), nan when the frame could not be measured or its range
        was withheld (ambiguous: its period unsure)."""
        site = self.site
        c = site.capture
        if b["distance_mm"] is not None:
            d = b["distance_mm"] / 1e3
        else:
            d = math.inf if b["reason"] == "low_snr" else math.nan
        return {"header": header(ns, beacon_frame(b["id"])), "radiation_type": ULTRASOUND,
                "field_of_view": 2 * math.radians(site.beam_half_angle_deg),
                "min_range": site.distance_mm(b["id"], 0) / 1e3,
                "max_range": site.distance_mm(b["id"], c["n_samples"] - c["window"]) / 1e3,
                "range": d}

    def diagnostic(self, fix, flt, ns):
        """valid, reason, settled and the rest of the fix as a DiagnosticStatus: OK for a
        settled fix, WARN while settling, ERROR for an invalid one."""
        level = (OK if fix["settled"] else WARN) if fix["valid"] else ERROR
        message = ("ok" if fix["settled"] else "ok, settling") if fix["valid"] else fix["reason"]
        values = [("seq", fix["seq"]), ("t_ms", fix["t_ms"]), ("valid", fix["valid"]),
                  ("reason", fix["reason"]), ("settled", fix["settled"])]
        if fix["valid"]:
            x, y, z = record_point_m(self.site, fix["x_mm"], fix["y_mm"], fix["z_mm"])
            values += [("x_m", "%.6f" % x), ("y_m", "%.6f" % y), ("z_m", "%.6f" % z)]
        values.append(("residual_mm", "%.3f" % fix["residual_mm"]))
        values.append(("ranges", " ".join(
            "%d:%s" % (b["id"], b["reason"] if b["distance_mm"] is None
                       else "%.6f" % b["distance_mm"]) for b in fix["beacons"])))
        if flt is not None:
            values += [("filter_state", flt["state"]), ("filter_used", flt["used"]),
                       ("filter_gated", flt["gated"])]
        status = {"level": level, "name": "usloc: fix", "message": message,
                  "hardware_id": "usloc tag, site %s" % self.site.name,
                  "values": [{"key": k, "value": str(v).lower() if isinstance(v, bool)
                              else str(v)} for k, v in values]}
        return {"header": header(ns, ""), "status": [status]}

    def frames(self, ns):
        """map -> each beacon's frame: at the beacon, x along its beam (down)."""
        return {"transforms": [
            {"header": header(ns), "child_frame_id": beacon_frame(b.id),
             "transform": {"translation": _point(beacon_map_m(self.site, b)),
                           "rotation": BEAM_DOWN}} for b in self.site.beacons]}

    def beacons(self, ns):
        """Per beacon: a sphere, its label, its beam as a cone down to the map's z = 0 (the
        site's half-angle, usloc.coverage) and the cone's footprint there."""
        tan = math.tan(math.radians(self.site.beam_half_angle_deg))
        markers = []
        for b in self.site.beacons:
            p = beacon_map_m(self.site, b)
            markers.append(_marker(ns, "beacons", b.id, SPHERE, (0.1, 0.1, 0.1), BLUE, pose=p))
            markers.append(_marker(ns, "labels", b.id, TEXT, (0.0, 0.0, 0.12), WHITE,
                                   pose=(p[0], p[1], p[2] + 0.12), text="beacon %d" % b.id))
            if p[2] <= 0:
                continue  # at or below the map's z = 0: no cone down to it
            ring = [(p[0] + p[2] * tan * math.cos(a), p[1] + p[2] * tan * math.sin(a), 0.0)
                    for a in (2 * math.pi * k / CONE_SEGMENTS for k in range(CONE_SEGMENTS + 1))]
            tris = []
            for k in range(CONE_SEGMENTS):
                tris += [p, ring[k], ring[k + 1]]
            markers.append(_marker(ns, "beams", b.id, TRIANGLES, (1.0, 1.0, 1.0),
                                   BLUE[:3] + (0.12,), points=tris))
            markers.append(_marker(ns, "footprints", b.id, LINE_STRIP, (0.01, 0.0, 0.0),
                                   BLUE[:3] + (0.8,), points=ring))
        return {"markers": markers}

    def track_marker(self, ns):
        return _marker(ns, "track", 0, LINE_STRIP, (0.01, 0.0, 0.0), RED,
                       points=[(q["x"], q["y"], q["z"]) for q in self.track])


def _marker(ns, space, mid, kind, scale, rgba, pose=(0.0, 0.0, 0.0), points=(), text=""):
    r, g, b, a = rgba
    return {"header": header(ns), "ns": "usloc/" + space, "id": mid, "type": kind, "action": 0,
            "pose": {"position": _point(pose), "orientation": {"w": 1.0}},
            "scale": _point(scale), "color": {"r": r, "g": g, "b": b, "a": a},
            "points": [_point(q) for q in points], "text": text}
