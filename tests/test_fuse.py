"""usloc.fuse, the range EKF: equal to an independent numpy reference (tests/fuse_sim.py) on
CPython, bit for bit the same on the MicroPython unix port, heap-neutral there, float32-safe,
consistent (NEES in its chi-square band over long runs) and gating echoes and period slips."""
import math
import struct

import numpy as np
import pytest

from conftest import run_micropython
from fuse_sim import PAPER, Reference, circle, line, random_walk, ranges, start_stop
from usloc import fuse

Q_XY, Q_Z = 2.5e5, 1.0e3  # order 2 (white acceleration, mm^2/s^3)
ORDERS = [(2, Q_XY), (3, 1.0e7)]  # and order 3 (white jerk, mm^2/s^5: the tag's)
SIGMA = 1.0  # mm, the range noise of the runs (a settled usloc range: 0.6-1.2 mm)


def chi2_band(k, conf):
    """Two-sided conf band of chi-square with k degrees of freedom (Wilson-Hilferty: within
    0.1 % for k >= 100)."""
    z = {0.95: 1.959964}[conf]
    c = 2.0 / (9 * k)
    return k * (1 - c - z * c ** 0.5) ** 3, k * (1 - c + z * c ** 0.5) ** 3


def run(rows, f, start, pos_var=100.0, vel_var=1.0e6):
    f.start(0, *start, pos_var, vel_var)
    out = []
    for j, t, b, d in rows:
        out.append(f.update(j, t, *b, d, SIGMA ** 2))
    return out


def stream(seed, n, q_xy=Q_XY, q_z=Q_Z, order=2):
    """Ranges of a random walk of white acceleration (order 2), or (order 3: white acceleration
    is too rough for a jerk model) of a 0.4 m circle driven at 1 m/s."""
    rng = np.random.default_rng(seed)
    states = random_walk(rng, n, q_xy, q_z) if order == 2 else \
        circle(n, 1000.0, centre=(500.0, 500.0))  # from (900, 500), at 1 m/s
    return states, ranges(rng, states, SIGMA)


@pytest.mark.parametrize("order, q", ORDERS)
def test_equals_the_numpy_reference(order, q):
    states, rows = stream(1, 600, order=order)
    rows[100] = rows[100][:3] + (rows[100][3] + 60.0,)  # an echo: both must gate it
    f = fuse.Filter(3, q, Q_Z, typecode="d", order=order)
    ref = Reference(q, Q_Z, fuse.GATE_CHI2, order)
    f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
    ref.start(0, (900.0, 500.0, 2720.0), 100.0, 1.0e6)
    worst_x = worst_p = 0.0
    for k, (j, t, b, d) in enumerate(rows):
        a = f.update(j, t, *b, d, SIGMA ** 2)
        assert a == ref.update(t, b, d, SIGMA ** 2), k
        worst_x = max(worst_x, float(np.max(np.abs(np.array(f.x) - ref.x)
                                            / np.sqrt(np.diag(ref.P)))))
        P = np.array(f.P).reshape(f.n, f.n)
        worst_p = max(worst_p, float(np.max(np.abs(P - ref.P) / np.sqrt(np.outer(
            np.diag(ref.P), np.diag(ref.P))))))
    assert worst_x < 1e-9 and worst_p < 1e-9, (worst_x, worst_p)
    assert f.gated == 1 and f.accepted == 599


ADAPT = (fuse.Q_XY, fuse.V_REF_MM_S, fuse.NIS_GAIN, fuse.ADAPT_DECADES, fuse.V_FAST_MM_S,
         fuse.V2_CAP, fuse.TAKE_UP_S, fuse.TAKE_UP_Q, fuse.TAKE_UP_FLOOR, fuse.A_DEAD_MM_S2,
         fuse.A_REF_MM_S2, fuse.HOLD_US)


def stand_then_circle(seed, stand, n, speed=1000.0, accel=2000.0, radius=400.0):
    """stand ranges at rest at (900, 500), then n - stand along a 0.4 m circle through it,
    starting at accel (mm/s^2) up to speed (mm/s): a start and a turn that lift the adaptive q."""
    rng = np.random.default_rng(seed)
    states = []
    for k in range(n):
        t = max(k - stand, 0) * 13744e-6
        ta = speed / accel
        s, v = (0.5 * accel * t * t, accel * t) if t < ta else (speed * (t - 0.5 * ta), speed)
        a = s / radius
        states.append(((k + 1) * 13744, np.array([
            500.0 + radius * math.cos(a), 500.0 + radius * math.sin(a), 2720.0,
            -v * math.sin(a), v * math.cos(a), 0.0, 0.0, 0.0, 0.0])))
    return states, ranges(rng, states, SIGMA)


def test_adaptive_q_equals_the_numpy_reference_and_spans_its_range():
    # the tag's filter: q from q_min standing to q_max at the start of a turn, and back to the
    # speed's Q_XY once the model holds again; every update equal to the reference's
    states, rows = stand_then_circle(6, 300, 900)
    f = fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX)
    ref = Reference(fuse.Q_XY_MIN, Q_Z, fuse.GATE_CHI2, 3, fuse.Q_XY_MAX, ADAPT)
    f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
    ref.start(0, (900.0, 500.0, 2720.0), 100.0, 1.0e6)
    qs = []
    for k, (j, t, b, d) in enumerate(rows):
        assert f.update(j, t, *b, d, SIGMA ** 2) == ref.update(t, b, d, SIGMA ** 2), k
        assert f.q_xy[0] == pytest.approx(ref.q[0], rel=1e-9), k
        assert np.max(np.abs(np.array(f.x) - ref.x) / np.sqrt(np.diag(ref.P))) < 1e-9, k
        qs.append(f.q_xy[0])
    qs = np.array(qs)
    # standing: q_min but for the chi-square noise of the innovations' mean (4.2e4 here: the
    # take-up of a lift of q, fuse.TAKE_UP_S, leaves the state a little livelier; 2.9e4 without)
    assert np.median(qs[200:300]) < 5 * fuse.Q_XY_MIN, np.percentile(qs[200:300], [50, 90])
    # the turn begun lifts q by over three decades (1.7e8; taken up, fuse.TAKE_UP_S, the start
    # no longer needs q_max, which it reached without)
    assert qs[300:340].max() > 1e3 * np.median(qs[200:300]), qs[300:340].max()
    # in it, at 1 m/s: the speed schedule's q, Q_XY (1 m/s / V_FAST)^2 = 3.3 Q_XY, as the speed
    # estimated (0.8-1.24 m/s here: q 0.6-1.5 times that)
    at_speed = fuse.Q_XY * (1000.0 / fuse.V_FAST_MM_S) ** 2
    assert np.all(qs[600:] >= 0.5 * at_speed) and 0.8 < np.median(qs[600:]) / at_speed < 1.3
    # and what it buys against the fixed q: standing and in the turn, xy error rms (mm)
    g = fuse.Filter(3, typecode="d")
    err = {"a": [], "f": []}
    for key, flt in (("a", f), ("f", g)):
        flt.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
        for k, (j, t, b, d) in enumerate(rows):
            flt.update(j, t, *b, d, SIGMA ** 2)
            err[key].append(math.hypot(flt.x[0] - states[k][1][0], flt.x[1] - states[k][1][1]))
    rms = {key: (float(np.sqrt(np.mean(np.square(e[100:300])))),
                 float(np.sqrt(np.mean(np.square(e[340:]))))) for key, e in err.items()}
    assert rms["a"][0] < 0.85 * rms["f"][0], rms  # standing: steadier (2.8 mm against 3.4)
    # turning: 3.65 against 3.4, the price of the speed schedule's q growing as v^2 (3.3 Q_XY
    # at 1 m/s), which follows the twin's turn entries (2 m/s^2 steps) where 1e7 slips periods
    assert rms["a"][1] < 1.12 * rms["f"][1], rms
    assert f.gated <= 2 and g.gated == 0  # the start taken up (a fixed q of 1e5 loses it)


def test_the_tags_options_equal_the_numpy_reference():
    # the tag's filter: adaptive q, soft updates (soft_nis), a range fused ungated (a track's
    # period moved back), ambiguous picks (fused at 18 mm^2, judged at their own variance) and a
    # restart that keeps the motion, every update against the reference's; ranges a period off
    # and 3-5 mm off inside the gate are softened, not gated
    states, rows = stand_then_circle(8, 100, 700)
    for k in range(250, 700, 37):
        rows[k] = rows[k][:3] + (rows[k][3] + (8.6 if k % 2 else 4.0),)
    f = fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX,
                    soft_nis=fuse.SOFT_NIS)
    ref = Reference(fuse.Q_XY_MIN, Q_Z, fuse.GATE_CHI2, 3, fuse.Q_XY_MAX, ADAPT, fuse.SOFT_NIS)
    f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
    ref.start(0, (900.0, 500.0, 2720.0), 100.0, 1.0e6)
    soft = 0
    for k, (j, t, b, d) in enumerate(rows):
        gate = k != 400
        if k == 400:  # a range 5 mm off fused as if known right
            d += 5.0
        if k == 500:  # a restart 10 mm off that keeps the motion
            x, y, z = states[k - 1][1][:3]
            vx = f.x[3]
            f.start(rows[k - 1][1], x + 10.0, y, z, 100.0, 1.0e4, fuse.ACC_VAR, True)
            ref.start(rows[k - 1][1], (x + 10.0, y, z), 100.0, 1.0e4, fuse.ACC_VAR, True)
            assert f.x[3] == vx != 0.0
        f.range_at(t, *b)  # the variance a track is handed to pick this range's period by
        assert f.pick_var(j) == pytest.approx(ref.pick_var(t, b, j, fuse._STEP_K,
                                                           fuse.STEP_CAP_MM2, fuse.EXCESS_GAIN),
                                              rel=1e-9), k
        var, judge = (AMBIGUOUS_MM2, SIGMA ** 2) if k % 11 == 5 else (SIGMA ** 2, 0.0)
        assert f.update(j, t, *b, d, var, gate, judge) == \
            ref.update(t, b, d, var, gate, j, judge), k
        soft += fuse.SOFT_NIS < f.last[1] <= fuse.GATE_CHI2 and gate
        assert f.q_xy[0] == pytest.approx(ref.q[0], rel=1e-9), k
        assert np.max(np.abs(np.array(f.x) - ref.x) / np.sqrt(np.diag(ref.P))) < 1e-9, k
        P = np.array(f.P).reshape(f.n, f.n)
        assert np.max(np.abs(P - ref.P) / np.sqrt(np.outer(np.diag(ref.P), np.diag(ref.P)))) \
            < 1e-9, k
    assert soft >= 10, soft


AMBIGUOUS_MM2 = 18.0  # device/tag.py's AMBIGUOUS_VAR_MM2: (P/2)^2


def test_an_ambiguous_pick_is_fused_wide_and_judged_by_its_own_variance(monkeypatch):
    # a turn's first range 4 mm off the prediction (at 0.3 m/s), its period pick ambiguous:
    # fused at (P/2)^2 it moves the state as such a range does, and lifts the innovations' mean
    # (the adaptive q, taken up) as a range of its own 1 mm^2 does; fused at (P/2)^2 alone it
    # hid the turn (the twin's square, seed 1 at 7.8 s: 19 slips in the turn's cascade, 6 now).
    # Without the hold after a stop (its speed estimate crosses V_REF here at times: q Q_XY)
    monkeypatch.setattr(fuse, "HOLD_US", 0)
    states, rows = stand_then_circle(3, 0, 400, speed=300.0)
    fs = [fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX,
                      soft_nis=fuse.SOFT_NIS) for _ in range(3)]
    for f in fs:
        f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
        for j, t, b, d in rows[:399]:
            f.update(j, t, *b, d, SIGMA ** 2)
    j, t, b, d = rows[399]
    wide_judged, own, wide = fs
    wide_judged.update(j, t, *b, d + 4.0, AMBIGUOUS_MM2, True, SIGMA ** 2)
    own.update(j, t, *b, d + 4.0, SIGMA ** 2)
    wide.update(j, t, *b, d + 4.0, AMBIGUOUS_MM2)
    assert wide_judged.nis[0] == pytest.approx(own.nis[0], rel=1e-12)
    assert list(wide_judged.x) == list(wide.x)
    # q 8.5e6 against 4.8e6 (the speed's), the lift taken up in the covariance
    assert wide_judged.q_xy[0] > 1.5 * wide.q_xy[0], (wide_judged.q_xy[0], wide.q_xy[0])
    assert wide_judged.P[0] > wide.P[0] and wide_judged.P[fs[0].n + 1] > wide.P[fs[0].n + 1]
    # and the excess that widens the slot's next pick (pick_var) is the own variance's: 4 mm
    # off is 12 mm^2 over s = 3.7 mm^2, and nothing over 18 more. Judged at 18 it hid the
    # twin's starts from rest (stop-and-go seed 1 at 10.3 s: two ranges of the beacon the start
    # runs along 3 and 2 mm off, the second ambiguous; the third then picked by a prediction
    # 7 mm off handed at 5 mm^2: a slip, then 6 more)
    assert wide_judged.excess[j] == pytest.approx(own.excess[j], rel=1e-9)
    assert own.excess[j] > 10.0 and wide.excess[j] == 0.0, (own.excess[j], wide.excess[j])


def test_soft_updates_keep_a_slip_from_throwing_the_filter_off():
    # 1 m/s on a 0.4 m circle (2.5 m/s^2), the tag's adaptive q: one range in 60 a period
    # (8.6 mm) long. What such a range does to the state: the xy error (rms and max) over the 10
    # ranges after each, softened (soft_nis) against plain updates
    states, rows = stand_then_circle(2, 0, 1500)
    bad = set(range(200, 1500, 60))
    for k in bad:
        rows[k] = rows[k][:3] + (rows[k][3] + 8.6,)
    err = {}
    for soft in (0.0, fuse.SOFT_NIS):
        f = fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX, soft_nis=soft)
        f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
        e = []
        for k, (j, t, b, d) in enumerate(rows):
            f.update(j, t, *b, d, SIGMA ** 2)
            if any(0 <= k - s < 10 for s in bad):
                e.append(math.hypot(f.x[0] - states[k][1][0], f.x[1] - states[k][1][1]))
        err[soft] = (float(np.sqrt(np.mean(np.square(e)))), max(e))
    plain, soft = err[0.0], err[fuse.SOFT_NIS]
    # rms 8.9 against 13.7 mm; the largest error 42 mm both (without the take-up of a lifted q,
    # fuse.TAKE_UP_S: 9.1 against 15.7, 47 against 63)
    assert soft[0] < 0.8 * plain[0] and soft[1] < 1.05 * plain[1], err


PERIOD_MM = 8.575  # one 40 kHz period in air


def picked_slips(seed, handed, coarse_sd=1.5, coarse_var=6.0, rows=None, from_us=0):
    """A start and a stop at 2 m/s^2 (rows, default fuse_sim.start_stop()), each range's period
    from from_us on picked as a carrier track picks it (usloc.track: the period nearest the
    prediction + w (coarse - prediction), w = V / (V + coarse_var), V the variance handed over,
    handed(f, j)) and fused as the tag fuses it, slips and all (before: on its right period):
    the ranges a period off."""
    rng = np.random.default_rng(seed)
    f = fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX,
                    soft_nis=fuse.SOFT_NIS)
    f.start(0, 900.0, 500.0, 2720.0, 9.0, 1.0e6)
    slips = 0
    for k, (t, p) in enumerate(rows or start_stop()):
        j = k % 3
        true = math.dist(p, PAPER[j])
        pred = f.range_at(t, *PAPER[j])
        v = handed(f, j)
        w = v / (v + coarse_var)
        point = pred + w * (true + rng.normal(0.0, coarse_sd) - pred)
        n = round((point - true) / PERIOD_MM) if t >= from_us else 0
        slips += n != 0
        f.update(j, t, *PAPER[j], true + n * PERIOD_MM + rng.normal(0.0, 0.7), SIGMA ** 2)
    return slips


def test_a_start_and_a_stop_keep_their_periods(monkeypatch):
    # the covariance taking up a lifted q (TAKE_UP_S) against a q lifted for the next
    # prediction alone, coarse estimates 2 mm rms (the twin's stop-and-go: 1.6-2.5): over 40
    # runs 23 slips against 47 (30 against 58 before q's acceleration term, A_DEAD_MM_S2)
    pick = lambda f, j: f.pick_var(j)  # noqa: E731
    new = sum(picked_slips(s, pick, 2.0) for s in range(40))
    monkeypatch.setattr(fuse, "TAKE_UP_S", 0.0)
    old = sum(picked_slips(s, pick, 2.0) for s in range(40))
    assert new <= 30 and old >= 40, (new, old)
    # without the take-up, handed pick_var (the prediction's variance times nis, plus what a
    # 2 m/s^2 step the filter has not taken up does, and the slot's last innovation's excess)
    # against the prediction's variance times nis alone (session 5's tag: 53-161 slips on the
    # twin's stop-and-go at 2 m/s), coarse 1.5 mm rms: 8 slips against 34
    new = sum(picked_slips(s, pick) for s in range(40))
    old = sum(picked_slips(s, lambda f, j: f.pred[1] * f.nis[0]) for s in range(40))
    assert new <= 10 and old >= 25, (new, old)


def test_a_robot_that_stopped_starts_again_on_its_periods(monkeypatch):
    # stopped 0.5 s, the robot starts again at 2 m/s^2 (the twin's stop-and-go at each corner):
    # q held at Q_XY for HOLD_US after the speed fell under V_REF (without the hold it is
    # 1.2e4-3.6e4 as the robot starts again, 10 runs), coarse estimates 2 mm rms, the periods
    # picked from the rest's last 0.2 s on: over 40 runs 1 slip against 14 (rest 1 s: 4, 6)
    pick = lambda f, j: f.pick_var(j)  # noqa: E731
    rows = start_stop(starts=2, rest_s=0.5)
    second = int(2.3e6)  # stand 1 s, the first leg 1 s, the rest's last 0.2 s
    held = sum(picked_slips(s, pick, 2.0, rows=rows, from_us=second) for s in range(40))
    monkeypatch.setattr(fuse, "HOLD_US", 0)
    free = sum(picked_slips(s, pick, 2.0, rows=rows, from_us=second) for s in range(40))
    assert held <= 4 and free >= 10, (held, free)


def test_the_hold_ends_and_never_comes_back_with_the_clock():
    # the filter's speed over V_REF once, then ranges at rest: q is Q_XY at least for HOLD_US,
    # then back near q_min; standing on, a range every 0.5 s past two wraps of the clock
    # (2^30 us), the hold's instant pinned HOLD_US back (fuse._adapt) never puts q back up
    # (from 20 s into that cadence on: its first ranges, each 0.5 s on, the state's
    # acceleration carried over, see speeds over V_REF)
    f = fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX)
    f.start(0, 900.0, 500.0, 2720.0, 1.0, 1.0)
    f.x[3] = 1.2 * fuse.V_REF_MM_S
    rng = np.random.default_rng(3)
    times = [k * 13744 for k in range(1, 500)]  # 6.9 s, a range a slot
    times += [times[-1] + k * 500000 for k in range(1, 2 * (1 << 30) // 500000)]
    qs = []
    for k, t in enumerate(times):
        j = k % 3
        d = math.dist((900.0, 500.0, 2720.0), PAPER[j]) + rng.normal(0.0, SIGMA)
        f.update(j, t & 0x3FFFFFFF, *PAPER[j], d, SIGMA ** 2)
        qs.append(f.q_xy[0])
    t = np.array(times)
    qs = np.array(qs)
    assert qs[t < fuse.HOLD_US].min() >= fuse.Q_XY, qs[t < fuse.HOLD_US].min()
    after = qs[(t > fuse.HOLD_US + 500000) & (t < times[498])]
    assert np.median(after) < 5 * fuse.Q_XY_MIN, np.percentile(after, [50, 90])
    late = qs[t > times[499] + 20000000]
    assert len(late) > 4200 and late.max() < 0.1 * fuse.Q_XY, late.max()


def after_the_stop(seed, rest_s=0.5):
    """start_stop's ranges on their right periods (0.7 mm noise) through the tag's filter: over
    the first rest_s at rest, each predicted range's error (mm), and q at the halt."""
    rng = np.random.default_rng(seed)
    f = fuse.Filter(3, fuse.Q_XY_MIN, Q_Z, typecode="d", q_max=fuse.Q_XY_MAX,
                    soft_nis=fuse.SOFT_NIS)
    f.start(0, 900.0, 500.0, 2720.0, 9.0, 1.0e6)
    err = []
    q_halt = None
    for k, (t, p) in enumerate(start_stop()):
        j = k % 3
        true = math.dist(p, PAPER[j])
        pred = f.range_at(t, *PAPER[j])
        if 0.0 < t * 1e-6 - 2.0 < rest_s:  # start_stop: 1 s standing, 2 x 0.5 s ramps
            err.append(pred - true)
            q_halt = f.q_xy[0] if q_halt is None else q_halt
        f.update(j, t, *PAPER[j], true + rng.normal(0.0, 0.7), SIGMA ** 2)
    return np.array(err), q_halt


def test_a_robot_braked_to_a_halt_is_not_left_decelerating(monkeypatch):
    # 40 runs: as the robot halts, q is Q_XY (the acceleration's term, A_DEAD_MM_S2), so the
    # filter lets go of the braking; over its first 0.5 s at rest the predicted ranges (what the
    # tracks pick periods by) are 1.05 mm rms off, 99 % within 2.95. By speed alone q is 1.1e5
    # at the halt, the acceleration still ~1200 mm/s^2 0.14 s later: 1.29 mm rms, 3.81. The
    # acceleration's term alone: the hold after a stop (HOLD_US) keeps q at Q_XY either way
    monkeypatch.setattr(fuse, "HOLD_US", 0)

    def figures():
        runs = [after_the_stop(s) for s in range(40)]
        e = np.abs(np.concatenate([r[0] for r in runs]))
        return np.sqrt(np.mean(e ** 2)), np.percentile(e, 99), np.median([r[1] for r in runs])
    rms, p99, q = figures()
    monkeypatch.setattr(fuse, "A_DEAD_MM_S2", 1.0e30)
    rms0, p990, q0 = figures()
    assert q >= 0.9 * fuse.Q_XY and q0 < 1.0e6, (q, q0)
    assert rms < 0.9 * rms0 and p99 < 0.85 * p990, (rms, rms0, p99, p990)


@pytest.mark.parametrize("order, q", ORDERS)
def test_float32_storage_stays_with_the_double_filter(order, q):
    # the board's arrays are float32 (every stored number rounds to 24 bits): over 20 s of
    # ranges the state stays within 2 % of its own standard deviation of the double filter's,
    # P symmetric positive definite within 1 % on the diagonal
    states, rows = stream(2, 1500, order=order)
    f32 = fuse.Filter(3, q, Q_Z, typecode="f", order=order)
    f64 = fuse.Filter(3, q, Q_Z, typecode="d", order=order)
    assert run(rows, f32, (900.0, 500.0, 2720.0)) == run(rows, f64, (900.0, 500.0, 2720.0))
    P32 = np.array(f32.P).reshape(f32.n, f32.n)
    P64 = np.array(f64.P).reshape(f64.n, f64.n)
    dx = np.abs(np.array(f32.x) - np.array(f64.x)) / np.sqrt(np.diag(P64))
    assert dx.max() < 0.02, dx
    assert np.all(np.linalg.eigvalsh(P32) > 0)
    assert np.max(np.abs(np.diag(P32) / np.diag(P64) - 1)) < 0.01


@pytest.mark.parametrize("order, q, n", [(2, Q_XY, 600), (3, 1.0e5, 400)])
def test_nees_within_its_chi_square_band(order, q, n):
    # 40 runs of 8 s (order 3: 5.5 s) of the filter's own model (white acceleration or jerk,
    # 1 mm range noise): the mean over runs of the normalised estimation error squared (d = 6 or
    # 9 states) at each instant lies in its two-sided 95 % band of chi2(d M) / M for >= 90 % of
    # the instants after the first second (a consistent filter: 95 %), the grand mean within 5 %
    # of d
    m = 40
    dim = 3 * order
    nees = np.zeros((m, n))
    for r in range(m):
        rng = np.random.default_rng(100 + r)
        p0, v0, a0 = 100.0, 1.0e4, 1.0e4
        truth0 = (900.0 + rng.normal(0, 10.0), 500.0 + rng.normal(0, 10.0),
                  2720.0 + rng.normal(0, 10.0))
        vel0 = tuple(rng.normal(0, 100.0, 3))
        acc0 = tuple(rng.normal(0, 100.0, 3))
        states = random_walk(rng, n, q, Q_Z, truth0, vel0, order=order, a0=acc0)
        rows = ranges(rng, states, SIGMA)
        f = fuse.Filter(3, q, Q_Z, gate_chi2=1e30, typecode="d", order=order)
        f.start(0, 900.0, 500.0, 2720.0, p0, v0, a0)
        for k, (j, t, b, d) in enumerate(rows):
            f.update(j, t, *b, d, SIGMA ** 2)
            e = np.array(f.x) - states[k][1]
            nees[r, k] = e @ np.linalg.solve(np.array(f.P).reshape(dim, dim), e)
    lo, hi = chi2_band(dim * m, 0.95)
    mean = nees[:, 73:].mean(axis=0)
    inside = np.mean((mean >= lo / m) & (mean <= hi / m))
    assert inside >= 0.90, (inside, mean.min(), mean.max())
    assert abs(nees[:, 73:].mean() / dim - 1) < 0.05, nees[:, 73:].mean()


@pytest.mark.parametrize("path, q_xy, slips", [("line", 4.0e4, True), ("circle", Q_XY, False)])
def test_gate_throws_out_echoes_and_period_slips_only(path, q_xy, slips):
    # 1 mm range noise; every 25th range an echo (+30 to +200 mm) or one 40 kHz period
    # (+-8.6 mm) off: all of those gated, none of the good ones, and the xy error (rms) within
    # 10 % of the same filter's on the clean ranges. A period slip is gated only while the
    # predicted range is steadier than ~2 mm: on a straight line at 0.3 m/s with
    # q = 4e4 mm^2/s^3, yes;
    # on a 0.4 m circle at 1 m/s (2.5 m/s^2) with q = 2.5e5 the prediction's sigma is ~2.5 mm
    # over a beacon's 41 ms and 8.6 mm is within 3.5 sigma of it: there only echoes are tested
    rng = np.random.default_rng(7)
    states = line(600, 300.0) if path == "line" else circle(2000, 1000.0)
    clean = ranges(rng, states, SIGMA)
    rows = list(clean)
    bad = set(range(50, len(rows), 25))
    for k in bad:
        off = rng.choice([8.6, -8.6, 30.0, 200.0, rng.uniform(30, 200)] if slips else
                         [30.0, 200.0, rng.uniform(30, 200)])
        rows[k] = rows[k][:3] + (rows[k][3] + off,)
    f = fuse.Filter(3, q_xy, Q_Z, typecode="d", order=2)
    g = fuse.Filter(3, q_xy, Q_Z, typecode="d", order=2)
    f.start(0, *states[0][1][:3], 100.0, 1.0e6)
    g.start(0, *states[0][1][:3], 100.0, 1.0e6)
    ef = []
    eg = []
    for k in range(len(rows)):
        j, t, b, d = rows[k]
        assert f.update(j, t, *b, d, SIGMA ** 2) == (k not in bad), (k, f.last[0], f.last[1])
        assert g.update(j, t, *b, clean[k][3], SIGMA ** 2)
        ef.append(math.dist(f.x[:2], states[k][1][:2]))
        eg.append(math.dist(g.x[:2], states[k][1][:2]))
    rf = float(np.sqrt(np.mean(np.square(ef))))
    rg = float(np.sqrt(np.mean(np.square(eg))))
    assert rf <= 1.1 * rg and f.gated == len(bad) and g.gated == 0, (rf, rg)


def test_repeated_gating_is_counted_per_slot():
    # beacon 2 (slot 1) gives only an echo (+80 mm) from range 150 on, the robot on a circle at
    # 0.5 m/s: its run grows one a cycle, the others stay at 0, the filter follows on the other
    # two beacons for a while (within 12 mm after 3), but the direction they leave unobserved
    # grows uncertain until an echo passes (here the 7th, 0.3 s): so the tag reports a beacon
    # gated 3 times in a row and starts the filter again (device/tag.py)
    rng = np.random.default_rng(3)
    states = circle(300, 500.0)
    rows = ranges(rng, states, SIGMA)
    f = fuse.Filter(3, Q_XY, Q_Z, typecode="d", order=2)
    f.start(0, *states[0][1][:3], 100.0, 1.0e6)
    runs = []
    for k, (j, t, b, d) in enumerate(rows[:158]):
        f.update(j, t, *b, d + (80.0 if (j == 1 and k >= 150) else 0.0), SIGMA ** 2)
        runs.append(tuple(f.gated_run))
    assert runs[149] == (0, 0, 0) and runs[157] == (0, 3, 0)
    assert all(r[1] == (k - 148) // 3 for k, r in enumerate(runs) if k >= 150)
    assert all(r[0] == r[2] == 0 for r in runs)
    assert math.dist(f.x[:3], states[157][1][:3]) < 12.0


@pytest.mark.parametrize("order", [2, 3])
def test_predicted_range_is_the_state_moved_on(order):
    f = fuse.Filter(3, typecode="d", order=order)
    f.start(1000, 100.0, 200.0, 2720.0, 1.0, 1.0)
    f.x[3] = 1000.0  # 1 m/s along x
    if order == 3:
        f.x[7] = 2000.0  # and 2 m/s^2 along y: 0.4 mm in 20 ms
    d = f.range_at(1000 + 20000, 0.0, 0.0, 0.0)
    y = 200.0 + (0.4 if order == 3 else 0.0)
    assert d == pytest.approx(math.dist((120.0, y, 2720.0), (0, 0, 0)), abs=1e-9)
    assert list(f.x[:3]) == [100.0, 200.0, 2720.0]  # unchanged
    # the clock wraps at 2^30 us: 20 ms across the wrap is 20 ms
    f.start(0x3FFFFFFF - 9999, 100.0, 200.0, 2720.0, 1.0, 1.0)
    assert f.dt_s(10000) == pytest.approx(0.02)


MP_RUN = r"""
import gc, struct
from usloc import fuse
rows = []
with open(%r) as fh:
    for line in fh:
        v = line.split()
        rows.append((int(v[0]), int(v[1]), float(v[2]), float(v[3]), float(v[4]), float(v[5])))
f = fuse.Filter(3, %r, %r, typecode="d", order=%d, q_max=%r, soft_nis=%r)

def go(f, rows):
    f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
    acc = 0
    for k in range(len(rows)):
        j, t, bx, by, bz, d = rows[k]
        if f.update(j, t, bx, by, bz, d, 1.0):
            acc += 1
    return acc

acc = go(f, rows)
n = f.n
f.range_at(f.t_us + 13744, 900.0, 1500.0, 0.0)
pv = struct.pack("<3d", f.pick_var(0), f.pick_var(1), f.pick_var(2)).hex()
print(acc, struct.pack("<%%dd" %% n, *f.x).hex(), struct.pack("<%%dd" %% (n * n), *f.P).hex(), pv)

def heap(f, rows):  # in a function: a module-level loop would grow the globals dict
    f.start(0, 900.0, 500.0, 2720.0, 100.0, 1.0e6)
    rows = rows[:100]
    gc.collect()
    a = gc.mem_alloc()
    gc.disable()
    for k in range(len(rows)):  # no iterator object: a left-over one would show as net heap
        j, t, bx, by, bz, d = rows[k]
        f.update(j, t, bx, by, bz, d, 1.0)
    b = gc.mem_alloc()
    gc.enable()
    gc.collect()
    return b - a, gc.mem_alloc() - a

heap(f, rows)
gross, net = heap(f, rows)
print(gross // 100, net)
"""


@pytest.mark.parametrize("order, q, q_max, soft, stops", [o + (0.0, 0.0, False) for o in ORDERS]
                         + [(3, fuse.Q_XY_MIN, fuse.Q_XY_MAX, 0.0, False),  # adaptive q
                            (3, fuse.Q_XY_MIN, fuse.Q_XY_MAX, fuse.SOFT_NIS, False),  # the tag's
                            (3, fuse.Q_XY_MIN, fuse.Q_XY_MAX, fuse.SOFT_NIS, True)])  # its hold
def test_micropython_gives_the_same_bits_and_keeps_no_heap(tmp_path, order, q, q_max, soft,
                                                           stops):
    # stops: a start, a stop of 0.5 s and a start again (the hold after a stop, HOLD_US)
    if stops:
        rng = np.random.default_rng(4)
        rows = ranges(rng, start_stop(starts=2, rest_s=0.5), SIGMA)
    else:
        states, rows = stream(4, 400, order=order)
    rows[200] = rows[200][:3] + (rows[200][3] + 8.6,)  # a period slip, gated on both
    path = tmp_path / "ranges.txt"
    path.write_text("".join("%d %d %r %r %r %r\n" % (j, t, *b, d) for j, t, b, d in rows))
    out = run_micropython(MP_RUN % (str(path), q, Q_Z, order, q_max, soft)).split("\n")
    acc, xh, ph, pv = out[0].split()
    f = fuse.Filter(3, q, Q_Z, typecode="d", order=order, q_max=q_max, soft_nis=soft)
    want = sum(run(rows, f, (900.0, 500.0, 2720.0)))
    assert int(acc) == want and want >= len(rows) - 5
    assert xh == struct.pack("<%dd" % f.n, *f.x).hex()
    assert ph == struct.pack("<%dd" % (f.n * f.n), *f.P).hex()
    f.range_at(f.t_us + 13744, 900.0, 1500.0, 0.0)  # and the variance a track is handed
    assert pv == struct.pack("<3d", f.pick_var(0), f.pick_var(1), f.pick_var(2)).hex()
    gross, net = (int(v) for v in out[1].split())
    # net: nothing an update makes outlives it; gross: the boxed float temporaries (a 32 B GC
    # block each on the 64-bit unix port, 16 B on the STM32), reported here
    assert net == 0, (gross, net)
    assert gross <= (16000 if order == 2 else 40000), gross
    print("fuse update (order %d, q_max %g, soft_nis %g) on the MicroPython unix port: %d B "
          "allocated gross, %d net" % (order, q_max, soft, gross, net))


@pytest.mark.parametrize("order, q", ORDERS)
def test_predicted_range_variance_is_the_reference_prediction(order, q):
    # range_at's variance: h (F P F^T + Q) h^T of the reference's prediction, without moving
    states, rows = stream(5, 100, order=order)
    f = fuse.Filter(3, q, Q_Z, typecode="d", order=order)
    run(rows, f, (900.0, 500.0, 2720.0))
    ref = Reference(q, Q_Z, 1e30, order)
    ref.start(f.t_us, tuple(f.x[:3]), 1.0, 1.0)
    ref.x = np.array(f.x)
    ref.P = np.array(f.P).reshape(f.n, f.n)
    t = f.t_us + 30000
    d = f.range_at(t, 1800.0, 0.0, 0.0)
    ref.gate = -1.0  # gate everything: the reference only predicts
    ref.update(t, (1800.0, 0.0, 0.0), 0.0, 0.0)
    diff = ref.x[:3] - np.array([1800.0, 0.0, 0.0])
    u = diff / np.linalg.norm(diff)
    assert d == pytest.approx(np.linalg.norm(diff), abs=1e-9) and f.pred[0] == d
    assert f.pred[1] == pytest.approx(float(u @ ref.P[:3, :3] @ u), rel=1e-9)
