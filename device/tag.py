"""The tag controller: choose beacons, trigger and capture each, detect, range, solve, report.

Per fix: the beacons whose beams cover the last fix, the best-conditioned three of them (a cold
start or a lost track scans every beacon and keeps those that answer); for each, the radio
trigger, the capture, usloc.dsp -> site.distance_mm; then usloc.solve.locate and one record.
Captures are double-buffered: frame k is processed (detect, range, filter update) while frame
k+1 is being captured. In Tag.run each fix is pipelined into the next: when its last capture is
in, the next fix's beacons are chosen (from the fix before: this one is not solved yet) and its
first capture started, and the last frame, the solve and the records overlap that capture, so a
fix takes its captures alone while the CPU keeps up (usloc bench: m4_fix_period_ms). The
hardware face (hw_board or hw_virtual)
only sends packet bytes and fills frame buffers; the protocol lives here."""
import gc
import math
import os
import sys
import time

from micropython import const

from usloc import coverage, dsp, fuse, radio, ranging, records, solve
from usloc.sound_scale import HeightScale
from usloc import site as sitemod

SCAN_AFTER_INVALID = 2  # consecutive invalid fixes that count as a lost track
DROP_AFTER_MISSES = 3  # consecutive misses after which a tracked beacon is left out until a scan
KEEP_FRACTION = 0.8  # keep the current beacons while their geometry is this good vs the best
MASK_US = 0x3FFFFFFF  # clocks wrap at 2^30 us: small ints on the board, ticks arithmetic
RANGE_VAR_MM2 = 1.0  # a settled range's variance for the filter (usloc.fuse)
UNSETTLED_VAR_MM2 = 9.0  # a range whose period is not yet sure
# the filter's predicted range is given to the tracks (which weigh it by its variance against
# each frame's coarse estimate) while it runs and its variance is under PICK_VAR_MM2 (beyond, the
# coarse estimate decides anyway). The variance handed over is usloc.fuse's pick_var: the
# filter's times its innovations' running mean y^2 / s (nis: under 1 at speed, where q overstates
# the errors 2-3 times; over 1 at a turn's or a start's entry), plus what a start or a stop the
# filter has not yet taken up puts on the range, and that beacon's last innovation's excess; at
# most PICK_HANDED_MM2 (the coarse estimate decides; the most nis alone handed, 64 x 10.83)
PICK_VAR_MM2 = 64.0
PICK_HANDED_MM2 = 700.0
# how a range's period was picked (Tag.pick): clear of the boundary between two periods; within
# 1/AMBIGUOUS of a period of it (Track.margin_q8), fused with AMBIGUOUS_VAR_MM2 ((P/2)^2: either
# period), so that a slip fused does not move the prediction that picks the next periods, but
# judged by its own variance in the filter's innovation mean and its excess (a turn's or a
# start's first range is often such a pick: it must still lift the adaptive q and widen the next
# pick), and WITHHELD: the record says `ambiguous` instead of a number and the least-squares fix
# goes without it (every slip the twin's turns and stops left was one: on the square at 1 m/s,
# 5 of 81, usloc drive's ambiguous_ranges); or
# moved back by its track (Track.moved: the prediction followed a slip), fused ungated, which
# brings the filter back to it
PICK_CLEAR = const(0)
PICK_AMBIGUOUS = const(1)
PICK_MOVED = const(2)
AMBIGUOUS = 6
AMBIGUOUS_VAR_MM2 = 18.0
WITHHELD = b"ambiguous"  # the reason of an ambiguous pick's range: heard, fused, not reported
# A frame of noise alone passes dsp's min_snr_db (12 dB) about 1 % of the time (the largest of
# ~2700 windows' magnitudes): with 3 beacons a silent beacon would then give a valid fix metres
# off. So a beacon whose last capture gave no range is taken back only with two arrivals in a
# row that agree: within CONFIRM_MM plus what a robot at CONFIRM_SPEED_MM_US covers between them
# (two false arrivals in a row that agree: ~1e-5 a frame). A beacon's state, by slot:
HEARD = const(0)  # its last capture gave a range (or none was made yet): the next is taken
MISSED = const(1)  # its last capture gave none: the next arrival is held
HELD = const(2)  # its last capture's arrival is held: the next is taken if it agrees
CONFIRM_MM = 30.0
CONFIRM_SPEED_MM_US = 0.003  # 3 m/s
GATE_REPORT = 3  # ranges of a beacon gated out in a row: reported, the filter (and, with
#                  period_from "filter", the beacon's track) started again
# a range's instant: when its burst reached the tag, or when it was triggered (the twin's frames)
RANGE_EPOCHS = ("arrival", "trigger")
# who picks each range's 40 kHz period: the filter's predicted range while it is sure, or each
# beacon's carrier track alone (ranges independent of the filter, for whoever fuses them)
PERIOD_FROM = ("filter", "track")
STATUS_EVERY_US = 10000000  # a status notice (fixes, invalid, heap) every 10 s of the tag's clock
# Tag.run looks at the free heap every CHECK_EVERY fixes, between two (in the next fix's first
# capture), and collects when it is under COLLECT_BELOW bytes: gc.mem_free() walks the whole heap
# (~250 k instructions on the M4F, 16 k a fix). A steady fix there allocates 32 B (the records'
# two memoryview slices): a collection every ~1 700 fixes, the free heap kept over 19 KB.
CHECK_EVERY = 16
COLLECT_BELOW = 20480

DEFAULTS = {"site": "site.json", "output": "text", "beacons_per_fix": 3, "method": "lsq",
            "address": 99, "realtime": False, "fixes": -1, "range_epoch": "arrival",
            "period_from": "filter", "height_scale": 0,
            "board": {"spi": 1, "cs": "PB6", "ce": "PC7", "adc": "PA0"}}
_TEXT = const(1)  # Tag.mode bits: $USLOC sentences,
_MARVELMIND = const(2)  # Marvelmind packets
OUTPUTS = {"text": _TEXT, "marvelmind": _MARVELMIND, "both": _TEXT | _MARVELMIND}


period_us = sitemod.period_us  # one beacon's slot; its home is usloc.site (hw_virtual uses it)


def tracking_period_us(site, ranges_mm, margin_samples=50):
    """Stretch schedule (a model: the loop above still captures whole frames) when the arrivals
    are predicted from the last fix: capture only window starts within margin of each predicted
    arrival, plus one window, and send the next trigger one t0 before the current capture ends:
    that beacon's sound cannot reach the tag before the capture is over (its flight is longer
    than t0 for any range beyond ~1 m), and its own capture opens at its arrival - margin.
    ranges_mm: [(beacon id, predicted range mm)]."""
    from usloc import ranging

    c = site.capture
    cal = site.calibration
    total = 0.0
    for bid, d in ranges_mm:
        off = cal["offset_mm"] + cal["beacon_offset_mm"].get(bid, 0.0)
        index = ranging.index_for_distance(d, site.temp_c, site.rh, c["t0_us"], c["ts_us"],
                                           cal["scale"], off)
        total += (index + margin_samples + c["window"]) * c["ts_us"]
    return total


def _merge(where, user, defaults):
    """user's fields over a copy of defaults, as a site file's (usloc.site.fields: known names
    only), each of its default's type (a board pin or bus: int or str, as machine.Pin and SPI
    take either); a dict field merged field by field. SiteError names the field."""
    cfg = sitemod.fields(where, user, defaults)
    prefix = "" if where == "tag" else where + "."
    for k in user:
        v = user[k]
        d = defaults[k]
        if type(d) is dict:
            cfg[k] = _merge(prefix + k, v, d)
        elif where == "board" and type(v) not in (int, str):
            raise sitemod.SiteError("board.%s: expected int or str" % k)
        elif where != "board" and type(v) is not type(d):
            raise sitemod.SiteError("%s%s: expected %s" % (prefix, k, type(d).__name__))
    return cfg


def load_config(path, notify):
    """tag.json merged over DEFAULTS (a partial "board" over its defaults); a missing file is
    fine, a bad one (unreadable, not UTF-8 JSON, a directory, a wrong field) is reported and the
    defaults are used. Read as a site file is (usloc.site.read_json)."""
    try:
        user = sitemod.read_json(path, path)
    except sitemod.FileMissing:
        return dict(DEFAULTS)
    except Exception as e:  # a SiteError; anything else must not stop the tag either
        notify(b"ERROR", "%s; using the defaults" % (str(e) or repr(e)))
        return dict(DEFAULTS)
    try:
        cfg = _merge("tag", user, DEFAULTS)
        sitemod.one_of("output", cfg["output"], sorted(OUTPUTS))
        sitemod.one_of("method", cfg["method"], solve.METHODS)
        sitemod.one_of("range_epoch", cfg["range_epoch"], RANGE_EPOCHS)
        sitemod.one_of("period_from", cfg["period_from"], PERIOD_FROM)
        sitemod.number("beacons_per_fix", cfg["beacons_per_fix"], 3, records.MAX_BEACONS)
        sitemod.number("address", cfg["address"], 0, 255)
        sitemod.number("fixes", cfg["fixes"], -1, 1 << 30)
        sitemod.number("height_scale", cfg["height_scale"], 0, 1 << 16)
        _name("site", cfg["site"])
    except Exception as e:
        notify(b"ERROR", "%s: %s; using the defaults" % (path, str(e) or repr(e)))
        return dict(DEFAULTS)
    return cfg


def _name(where, v):
    if not 0 < len(v) <= 255:
        raise sitemod.SiteError("%s: a path of 1..255 characters" % where)


def _unit_into(u, k, b, p):
    """u[3k], u[3k+1], u[3k+2] = the unit vector from p to b."""
    dx = b[0] - p[0]
    dy = b[1] - p[1]
    dz = b[2] - p[2]
    r = math.sqrt(dx * dx + dy * dy + dz * dz) or 1.0
    u[3 * k] = dx / r
    u[3 * k + 1] = dy / r
    u[3 * k + 2] = dz / r


def _among(v, items, n):
    """Whether v is one of items[:n]."""
    for k in range(n):
        if items[k] == v:
            return True
    return False


def _det3(u, a, b, c):
    """|det| of the unit vectors a, b, c of u (_unit_into): 0 when the three beacons line up
    as seen from p, largest when they are mutually orthogonal (the lowest dilution of
    precision)."""
    a *= 3
    b *= 3
    c *= 3
    return abs(u[a] * (u[b + 1] * u[c + 2] - u[b + 2] * u[c + 1])
               - u[a + 1] * (u[b] * u[c + 2] - u[b + 2] * u[c])
               + u[a + 2] * (u[b] * u[c + 1] - u[b + 1] * u[c]))


class Tag:
    """One controller: site, hardware face, output stream (write(bytes-like)), config."""

    def __init__(self, site, hw, out, cfg, enc=None):
        self.site = site
        self.hw = hw
        self.out = out
        self.cfg = cfg
        self.enc = enc or records.Encoder(cfg["address"])
        self.mode = OUTPUTS[cfg["output"]]
        cap = site.capture
        self.bufs = (bytearray(cap["n_samples"]), bytearray(cap["n_samples"]))
        self.pkt = bytearray(radio.PAYLOAD_BYTES)
        self.pos = {}
        for b in site.beacons:
            self.pos[b.id] = b.xyz()
        self.all_ids = site.ids()
        self.tracks = site.tracks()  # phase modes: each beacon's period from its own track
        m = records.MAX_BEACONS
        self.ids = [0] * m
        self.next_ids = [0] * m  # the next fix's beacons, chosen before this fix's records
        self.pending = 0  # beacons of the next fix whose first capture is running (fix(True))
        self.t_next = 0  # its trigger's instant
        self.captures = 0  # captures started: the buffer of the next is bufs[captures & 1]
        self.collections = 0  # Tag.run's gc.collect calls
        self.values = [0.0] * m
        self.reasons = [None] * m
        self.sure = [False] * m  # each range's period settled (usloc.track)
        self.pick = [PICK_CLEAR] * m  # and how its period was picked (PICK_*)
        self.tokens = [s.encode() for s in dsp.REASONS]
        self.fix_tokens = {}
        for s in solve.REASONS:
            self.fix_tokens[s] = s.encode()
        self.height = site.plane_z_mm if site.fix_height else None
        # height_scale (fixes): the speed of sound's scale measured from the fixes' height off
        # the site's plane, the tag's (a robot's deck); each range divided by its k
        self.scale = HeightScale(site.plane_z_mm, span=cfg["height_scale"]) \
            if cfg["height_scale"] else None
        self.solver = solve.Solver()  # its Fix is each fix's: overwritten by the next
        self.sel = {}  # m -> (m positions, m ranges) for the solver
        self.tan_half = math.tan(math.radians(site.beam_half_angle_deg))  # once, not per beacon
        self.per_fix = cfg["beacons_per_fix"]
        self.seq = 0
        # a restarted tag must not repeat the sequence a beacon acted on last (it would ignore
        # that trigger as a duplicate): start anywhere
        self.trigger_seq = int.from_bytes(os.urandom(2), "little") if hasattr(os, "urandom") else 0
        self.fixes = 0
        self.invalid_total = 0
        self.status_at = self.hw.now_us()
        self.last = None  # last valid position
        self.last_xyz = [0.0] * 3
        self.invalid = 0
        self.current = [0] * m  # beacons of the last tracked fix: the first n_current
        self.n_current = 0
        self.cover = [0] * max(3, len(self.all_ids))  # choose's candidates (_covering's)
        self.units = [0.0] * (3 * len(self.all_ids))  # _best_three's: a unit vector a candidate
        self.best = [0, 0, 0]  # and its choice
        self.misses = {}
        self.dropped = []
        self.scan_from = 0
        self.scanning = False  # this fix's beacons are a scan
        self.chose_scan = False  # choose's last choice is one
        self.pending_scan = False  # the pending fix's is one
        # the range filter (usloc.fuse): each range at the instant its burst reached the tag
        # ("arrival": trigger + flight; "trigger": the trigger's instant, as the twin renders)
        self.flt = fuse.Filter(len(self.all_ids), fuse.Q_XY_MIN, q_max=fuse.Q_XY_MAX,
                               soft_nis=fuse.SOFT_NIS)
        self.slot = {}
        for j in range(len(self.all_ids)):
            self.slot[self.all_ids[j]] = j
        self.t_trig = [0] * m  # each range's trigger and its instant (us)
        self.t_rng = [0] * m
        self.flight = cfg["range_epoch"] == "arrival"
        self.filter_picks = cfg["period_from"] == "filter"
        self.heard = [HEARD] * len(self.all_ids)  # by slot: HEARD, MISSED or HELD
        self.held_d = [0.0] * len(self.all_ids)  # by slot: the held arrival's distance (mm)
        self.held_t = [0] * len(self.all_ids)  # and its trigger's instant (us)
        self.kf_state = 0  # $USKF: 0 not running, 1 running, 2 (re)started at this fix
        self.kf_used = 0
        self.kf_gated = 0
        self.pred_var_q16 = 0  # the variance of _predicted_q8's arrival, (samples x 256)^2
        self.restart = False  # the filter starts again from this fix (_fuse_end)
        self.floor = site.records == "floor"
        self.kf_x = [0.0] * 6  # $USKF's state and covariance in the map frame (records "floor")
        self.kf_p = [0.0] * 9

    # -- output ---------------------------------------------------------------------------
    def notice(self, level, message):
        enc = self.enc
        enc.write_text(self.out, enc.notice(self.hw.now_us() // 1000, level, message))

    def _settled(self, fix, n):
        """A valid fix whose every range is on a sure 40 kHz period (usloc.track)."""
        settled = fix.ok
        for k in range(n):
            if self.reasons[k] is None and not self.sure[k]:
                settled = False
        return settled

    def _emit(self, t_ms, fix, n):
        enc = self.enc
        reason = self.fix_tokens.get(fix.reason) or fix.reason.encode()
        settled = self._settled(fix, n)
        f = self.flt
        x, y, z = fix.x, fix.y, fix.z  # threes: no tuple made
        kx, kp, kn = f.x, f.P, f.n
        if self.floor:  # the records in the site's map frame (usloc.site: Site.to_map)
            if fix.ok:
                x, y, z = self.site.to_map(x, y, z)
            kx, kp, kn = self._kf_map()
        if self.mode & _TEXT:
            enc.write_text(self.out, enc.fix_sentence(
                t_ms, self.seq, fix.ok, reason, settled, x, y, z, fix.residual_mm, n,
                self.ids, self.values, self.reasons))
            enc.write_text(self.out, enc.kf_sentence(
                t_ms, self.seq, self.kf_state, f.t_us, kx, kp, kn, self.kf_used,
                self.kf_gated))
        if self.mode & _MARVELMIND:
            enc.write_binary(self.out, enc.mm_position(t_ms, fix.ok, x, y, z))
            enc.write_binary(self.out, enc.mm_distances(t_ms, n, self.ids, self.values,
                                                        self.reasons))

    def _kf_map(self):
        """The filter's position, velocity and x, y, z covariance in the map frame, as $USKF
        reads them (x[0:6], P 3 x 3)."""
        f = self.flt
        x = self.kf_x
        P = self.kf_p
        n = f.n
        x[0], x[1], x[2] = self.site.to_map(f.x[0], f.x[1], f.x[2])
        x[3], x[4], x[5] = self.site.to_map(f.x[3], f.x[4], f.x[5], True)
        P[0], P[1], P[4] = self.site.to_map_cov(f.P[0], f.P[1], f.P[n + 1])
        P[8] = f.P[2 * n + 2]
        return x, P, 3

    # -- choosing beacons -------------------------------------------------------------------
    def choose(self, ids):
        """Fill ids with the next fix's beacons; returns how many. In lists made once (cover,
        current, best): nothing allocated, however many beacons the site has."""
        if self.last is None:
            return self._scan(ids)
        self.chose_scan = False
        p = self.last
        cands = self.cover
        n = self._covering(p)
        if n < 3:  # at the edge of coverage: add the nearest others that answer
            n = self._add_nearest(cands, n, 3, p, self.all_ids, len(self.all_ids))
        if n < 3:
            return self._scan(ids)
        cur = self.current
        kept = self.n_current >= 3
        for k in range(self.n_current):
            kept = kept and _among(cur[k], cands, n)
        if n == 3:  # no choice: the same three, in the current order if they are kept
            three = cur if kept else cands
        else:
            three = self._best_three(cands, n, p, cur if kept else None)
        for k in range(3):
            ids[k] = three[k]
        m = self._add_nearest(ids, 3, self.per_fix, p, cands, n)
        for k in range(m):
            cur[k] = ids[k]
        self.n_current = m
        return m

    def _add_nearest(self, out, n, want, p, pool, pool_n):
        """out[n:want] = the beacons of pool[:pool_n] nearest p in the plane, nearest first,
        that are not in out[:n] nor left out; returns how many out holds."""
        while n < want:
            near = -1
            near_d = 0.0
            for k in range(pool_n):
                i = pool[k]
                if _among(i, out, n) or i in self.dropped:
                    continue
                b = self.pos[i]
                d = (b[0] - p[0]) * (b[0] - p[0]) + (b[1] - p[1]) * (b[1] - p[1])
                if near < 0 or d < near_d:
                    near = i
                    near_d = d
            if near < 0:
                break
            out[n] = near
            n += 1
        return n

    def _covering(self, p):
        """coverage.covering less the left-out beacons into self.cover, from the positions and
        the tangent kept; returns how many."""
        out = self.cover
        n = 0
        t = self.tan_half
        for i in self.all_ids:
            if i in self.dropped:
                continue
            b = self.pos[i]
            dx = p[0] - b[0]
            dy = p[1] - b[1]
            dz = p[2] - b[2]
            if dz > 0.0 and math.sqrt(dx * dx + dy * dy) <= dz * t:
                out[n] = i
                n += 1
        return n

    def _best_three(self, cands, n, p, cur):
        """The best-conditioned three of cands[:n]; cur's first three instead while they are
        within KEEP_FRACTION of it (hysteresis: no hand-over back and forth at a boundary).
        Into self.best, returned."""
        u = self.units
        for k in range(n):
            _unit_into(u, k, self.pos[cands[k]], p)
        best_g = -1.0
        ba = bb = bc = 0
        for a in range(n):
            for b in range(a + 1, n):
                for c in range(b + 1, n):
                    g = _det3(u, a, b, c)
                    if g > best_g:
                        best_g = g
                        ba = a
                        bb = b
                        bc = c
        best = self.best
        if cur is not None and _det3(u, cands.index(cur[0]), cands.index(cur[1]),
                                     cands.index(cur[2])) >= KEEP_FRACTION * best_g:
            best[0] = cur[0]
            best[1] = cur[1]
            best[2] = cur[2]
        else:
            best[0] = cands[ba]
            best[1] = cands[bb]
            best[2] = cands[bc]
        return best

    def _scan(self, out):
        self.chose_scan = True
        ids = self.all_ids
        n = min(len(ids), records.MAX_BEACONS)
        for k in range(n):
            out[k] = ids[(self.scan_from + k) % len(ids)]
        self.scan_from = (self.scan_from + n) % len(ids)
        return n

    # -- one fix ----------------------------------------------------------------------------
    def _prepare(self, bid):
        """Beacon bid's trigger packet into self.pkt, made before the wait _fire follows."""
        radio.encode_into(self.pkt, self.site.network, bid, self.trigger_seq)
        self.trigger_seq = (self.trigger_seq + 1) & 0xFFFF

    def _fire(self):
        """Send self.pkt, its capture into the buffer not being processed; the instant."""
        buf = self.bufs[self.captures & 1]
        self.captures += 1
        t = self.hw.now_us()
        self.hw.start(self.pkt, buf)
        return t

    def _flight_us(self, index):
        c = self.site.capture
        return int(c["t0_us"] + index * c["ts_us"]) if self.flight else 0

    def _predicted_q8(self, k):
        """The filter's arrival (samples x 256) for range k if its range is sure enough, else -1
        (the beacon's track predicts on its own); its variance in self.pred_var_q16."""
        f = self.flt
        if not (f.running and self.filter_picks):
            return -1
        b = self.pos[self.ids[k]]
        d = f.range_at(self.t_trig[k], b[0], b[1], b[2], not self.flight)
        if self.flight:  # at the arrival: the flight of that range, once more
            d = f.range_at(self.t_trig[k] + self._flight_us(self._index(k, d)), b[0], b[1], b[2])
        if f.pred[1] > PICK_VAR_MM2:
            return -1
        v = f.pick_var(self.slot[self.ids[k]])
        i = self._index(k, d)
        # mm^2 -> (samples x 256)^2: the index moves (index(d + 1) - index(d)) a mm
        g = (self._index(k, d + 1.0) - i) * 256.0
        self.pred_var_q16 = int((v if v < PICK_HANDED_MM2 else PICK_HANDED_MM2) * g * g + 0.5)
        return int(i * 256 + 0.5) if i > 0 else -1

    def _index(self, k, d):
        cal = self.site.calibration
        c = self.site.capture
        off = cal["offset_mm"] + cal["beacon_offset_mm"].get(self.ids[k], 0.0)
        if self.scale is not None:  # d is a true range: the air's makes it k times that
            d *= self.scale.k
        return ranging.index_for_distance(d, self.site.temp_c, self.site.rh, c["t0_us"],
                                          c["ts_us"], cal["scale"], off)

    def _measure(self, k, frame):
        j = self.slot[self.ids[k]]
        if frame is None:
            self.reasons[k] = b"no_frame"
            self.heard[j] = MISSED
            return
        pq = self._predicted_q8(k)
        r = self.tracks.detect(self.ids[k], frame, pq, self.pred_var_q16)
        self.sure[k] = self.tracks.settled
        tr = self.tracks
        self.pick[k] = PICK_MOVED if tr.moved else (
            PICK_CLEAR if tr.margin_q8 * AMBIGUOUS > tr.det.period_q8 else PICK_AMBIGUOUS)
        if r.code != dsp.ARRIVAL_OK:
            self.reasons[k] = self.tokens[r.code]
            self.heard[j] = MISSED
            return
        d = self.site.distance_mm(self.ids[k], r.index)
        if self.scale is not None:
            d /= self.scale.k
        t = self.t_trig[k]
        if self.heard[j] != HEARD and not (
                self.heard[j] == HELD and abs(d - self.held_d[j])
                <= CONFIRM_MM + CONFIRM_SPEED_MM_US * ((t - self.held_t[j]) & MASK_US)):
            self.heard[j] = HELD  # after a miss: held until the next arrival agrees
            self.held_d[j] = d
            self.held_t[j] = t
            self.reasons[k] = b"unconfirmed"
            return
        self.heard[j] = HEARD
        self.values[k] = d
        self.t_rng[k] = (t + self._flight_us(r.index)) & MASK_US
        # withheld only when the filter picked: at a cold start the tracks' own picks are all the
        # first fixes have (withheld too, a 2 m/s start never settled in the twin)
        self.reasons[k] = WITHHELD if pq >= 0 and self.pick[k] == PICK_AMBIGUOUS else None

    def _heard(self, k):
        """Range k was measured: reported, or withheld as an ambiguous pick (its beacon answered,
        the filter fuses it)."""
        return self.reasons[k] is None or self.reasons[k] is WITHHELD

    def fix(self, pipelined=False):
        """One fix. pipelined (and not a scan): while its last capture runs, the next fix's
        beacons are chosen (from the state this fix began with: the fix before's position) and
        their first capture starts when it is in; the next call begins with that capture
        (Tag.run). Each range goes into the filter as it is measured."""
        ids = self.ids
        n = self.pending
        if n:
            self.pending = 0
            for k in range(n):
                ids[k] = self.next_ids[k]
            self.t_trig[0] = self.t_next
            self.scanning = self.pending_scan
        else:
            n = self.choose(ids)
            self.scanning = self.chose_scan
            self._prepare(ids[0])
            self.t_trig[0] = self._fire()
        t_ms = (self.t_trig[0] // 1000) & MASK_US
        self._fuse_begin()
        for k in range(n):
            more = k + 1 < n
            if more:  # the next packet made while capture k runs: only its start follows it
                self._prepare(ids[k + 1])
            elif pipelined and not self.scanning:  # a scan's next choice needs its answers
                self.pending = self.choose(self.next_ids)
                self.pending_scan = self.chose_scan
                self._prepare(self.next_ids[0])
            frame = self.hw.wait()
            if more:
                self.t_trig[k + 1] = self._fire()
            elif self.pending:
                self.t_next = self._fire()
            self._measure(k, frame)
            self._fuse_range(k)
        pts, dist = self._answered(n)
        self.tracks.keep_only(ids, n)
        fix = self.solver.locate(pts, dist, self.cfg["method"], self.height)
        if self.scale is not None and self._settled(fix, n):
            self.scale.update(pts, dist, len(dist), fix.x, fix.y)
        self._fuse_end(fix, n)
        self._emit(t_ms, fix, n)
        self._track(fix, n)
        self.seq = (self.seq + 1) & 0xFFFF
        self.fixes += 1
        return fix

    def _answered(self, n):
        """The answered beacons' positions and ranges: two lists of their count, made once."""
        m = 0
        for k in range(n):
            if self.reasons[k] is None:
                m += 1
        sel = self.sel.get(m)
        if sel is None:
            sel = self.sel[m] = ([None] * m, [0.0] * m)
        pts, dist = sel
        m = 0
        for k in range(n):
            if self.reasons[k] is None:
                pts[m] = self.pos[self.ids[k]]
                dist[m] = self.values[k]
                m += 1
        return sel

    def _fuse_begin(self):
        """The fix's ranges go into the filter each at its own instant (_fuse_range); a beacon
        gated out GATE_REPORT times in a row is reported and the filter starts again from the
        fix (_fuse_end)."""
        f = self.flt
        self.kf_used = self.kf_gated = 0
        if f.running and f.dt_s(self.t_trig[0]) > fuse.MAX_DT_S:
            f.running = False
        self.restart = not f.running

    def _fuse_range(self, k):
        f = self.flt
        if f.running and self._heard(k):
            b = self.pos[self.ids[k]]
            j = self.slot[self.ids[k]]
            var = RANGE_VAR_MM2 if self.sure[k] else UNSETTLED_VAR_MM2
            pick = self.pick[k]
            judge = 0.0
            if pick == PICK_AMBIGUOUS:
                judge = var
                var = AMBIGUOUS_VAR_MM2
            if f.update(j, self.t_rng[k], b[0], b[1], b[2], self.values[k], var,
                        pick != PICK_MOVED, judge):
                self.kf_used += 1
            else:
                self.kf_gated += 1
                if f.gated_run[j] == GATE_REPORT:
                    self.restart = True
                    # the track too when the filter picks its periods (period_from "track":
                    # the ranges stay the tracks' own)
                    track = self.tracks.tracks[j] if self.filter_picks else None
                    self.notice(b"WARN", "beacon %d: %d ranges in a row gated out; %s restarted"
                                % (self.ids[k], GATE_REPORT,
                                   "the filter" if track is None else "its track and the filter"))
                    if track is not None:
                        track.reset()

    def _fuse_end(self, fix, n):
        f = self.flt
        self.kf_state = 1 if f.running else 0
        if self.restart and fix.ok:
            last = 0
            for k in range(n):
                if self.reasons[k] is None:
                    last = k
            sd = 3.0 * fix.gdop if fix.gdop > 1.0 else 3.0
            # a restart of a running filter keeps its motion (a robot at 1 m/s is not at rest)
            f.start(self.t_rng[last], fix.x, fix.y, fix.z, sd * sd, 1.0e6, fuse.ACC_VAR,
                    f.running)
            self.kf_state = 2

    def _track(self, fix, n):
        if self.scanning:
            self._scanned(fix, n)
        else:
            for k in range(n):
                b = self.ids[k]
                self.misses[b] = 0 if self._heard(k) else self.misses.get(b, 0) + 1
                if self.misses[b] >= DROP_AFTER_MISSES and b not in self.dropped:
                    self.dropped.append(b)
                    self.notice(b"WARN", "beacon %d: no answer %d times, left out until the next "
                                "scan" % (b, DROP_AFTER_MISSES))
        if fix.ok:
            self._remember(fix.x, fix.y, fix.z)
            self.invalid = 0
            return
        self.invalid_total += 1
        if self._withheld_only(fix, n):
            # the filter's position for the next choice (it runs: a range is withheld only on
            # its prediction), so that the triples chosen are those a valid fix would have made
            x = self.flt.x
            self._remember(x[0], x[1], x[2])
            return
        self.invalid += 1
        if self.invalid >= SCAN_AFTER_INVALID and self.last is not None:
            self.last = None
            self.notice(b"WARN", "track lost after %d invalid fixes: scanning" % self.invalid)

    def _remember(self, x, y, z):
        """The position the next fix's beacons are chosen around (choose)."""
        last = self.last_xyz  # made once: choose reads it, never keeps it
        last[0] = x
        last[1] = y
        last[2] = z
        self.last = last

    def _withheld_only(self, fix, n):
        """An invalid fix whose beacons all answered, too few ranges left by those withheld: no
        sign of a lost track (at a corner two fixes in a row may each have one)."""
        if fix.reason != "count":
            return False
        for k in range(n):
            if not self._heard(k):
                return False
        return True

    def _scanned(self, fix, n):
        """After a scan's fix. Its own method: the comprehensions' closures would make _track
        allocate cells for self, n, p and a at every call."""
        # left out: the beacons that cover the fix and still gave nothing; one whose beam
        # does not reach the robot is silent as expected and comes back when it does
        silent = []
        if fix.ok:
            p = (fix.x, fix.y, fix.z)
            a = self.site.beam_half_angle_deg
            silent = [self.ids[k] for k in range(n) if not self._heard(k)
                      and coverage.covers(self.pos[self.ids[k]], p, a)]
            answered = sum(1 for k in range(n) if self._heard(k))
            left = " ".join(str(i) for i in silent) or "none"
            self.notice(b"WARN" if silent else b"INFO",
                        "scan: %d of %d answered; left out: %s" % (answered, n, left))
        self.dropped = silent
        self.misses = {}
        self.n_current = 0

    def run(self, fixes=-1):
        """fixes fixes (< 0: for ever), each but the last pipelined into the next."""
        while fixes != 0:
            fixes -= 1
            self.fix(fixes != 0)
            self.collect()
            if (self.hw.now_us() - self.status_at) & MASK_US >= STATUS_EVERY_US:
                self.status()

    def collect(self):
        """gc.collect at the first call (the start-up's garbage: without it the M4F's fixes ran
        ~0.8 M instructions slower, measured) and when the free heap is low (looked at every
        CHECK_EVERY fixes): here, never inside a fix (the allocator would collect wherever the
        heap ran out)."""
        if not self.collections or (self.fixes % CHECK_EVERY == 0
                                    and gc.mem_free() < COLLECT_BELOW):
            gc.collect()
            self.collections += 1

    def status(self):
        """The periodic notice: fixes, invalid fixes and the heap in use and free (bytes, after a
        collection: a steady figure shows no leak)."""
        gc.collect()
        self.status_at = self.hw.now_us()
        self.notice(b"INFO", "status: fixes %d, invalid %d, heap used %d, free %d%s"
                    % (self.fixes, self.invalid_total, gc.mem_alloc(), gc.mem_free(),
                       "" if self.scale is None else ", sound scale %.5f of %d fixes"
                       % (self.scale.k, self.scale.n)))


def make_hardware(cfg, capture, notify):
    """The hardware face: the unix port has no SPI or ADC, so it is the virtual one."""
    while True:
        try:
            if sys.platform == "linux":
                import hw_virtual

                return hw_virtual.VirtualHardware(capture, cfg["realtime"])
            import hw_board

            return hw_board.BoardHardware(capture, cfg["board"])
        except Exception as e:  # no radio, a wrong pin: said every second, never a crash
            notify(b"ERROR", "hardware: %r; retrying" % (e,))
            time.sleep(1)


def recover(hw, notify):
    """hw.recover() until it works (a world server or radio that is gone may fail it too)."""
    while True:
        try:
            hw.recover()
            return
        except Exception as e:
            notify(b"ERROR", "hardware: %r; retrying" % (e,))
            time.sleep(1)


def main(config_path="tag.json"):
    out = sys.stdout.buffer
    enc = records.Encoder()

    def notify(level, message):
        enc.write_text(out, enc.notice(time.ticks_ms() & MASK_US, level, message))

    cfg = load_config(config_path, notify)
    enc.address = cfg["address"]
    while True:
        try:
            site = sitemod.load(cfg["site"])
            break
        except Exception as e:  # a SiteError; whatever else, the tag must keep saying so
            # and again every second, until a good file is deployed
            notify(b"ERROR", str(e) or repr(e))
            time.sleep(1)
    hw = make_hardware(cfg, site.capture, notify)
    tag = Tag(site, hw, out, cfg, enc)
    tag.notice(b"INFO", "usloc tag: site %s, %d beacons, output %s"
               % (site.name, len(site.beacons), cfg["output"]))
    total = cfg["fixes"]  # < 0: for ever
    while total < 0 or tag.fixes < total:
        try:
            tag.run(total - tag.fixes if total >= 0 else -1)
        except Exception as e:  # lost hardware or a bug in one fix: say so, go on
            tag.pending = 0  # a next capture started is lost with the hardware: trigger again
            tag.notice(b"ERROR", "fix %d: %r" % (tag.fixes, e))
            recover(hw, tag.notice)
    tag.notice(b"INFO", "%d fixes done" % tag.fixes)
