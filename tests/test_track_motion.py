"""usloc.track where the tag moves from its first arrival on (a start in motion), and a coarse
estimate astray against a prediction: the second arrival keeps the coarse estimates' step once the
phase onsets moved, and a coarse estimate over 4 sigma off yet within a period of the prediction
is not weighed. Arrivals synthesized as in tests/test_track.py."""
import numpy as np

from conftest import run_micropython
from usloc import track

PER = 1600  # samples x 256
OFF = 560


def moving_start(seed, step_q8, noise_q8=160, n=8):
    """Arrivals of a tag whose range moves step_q8 a trigger from the first on, bending by
    P/8 a trigger^2 (the paper's site at 1 m/s: 0.6-1.8 P a trigger, up to 0.16 P bend);
    coarse noise noise_q8 (0.1 P: the twin's in the middle of the site). (fine, coarse, truth)."""
    rng = np.random.default_rng(seed)
    out = []
    for t in range(n):
        s = 300000 + step_q8 * t + (PER // 8) * t * t // 2
        out.append((s % PER, s - OFF + int(rng.normal(0, noise_q8)), s))
    return out


def test_a_start_in_motion_takes_the_second_arrival_on_its_period():
    # 0.6 P a trigger: the second arrival's phase is 0.34 P from the first's, mod P. Unwrapped
    # at slope 0 (session 5: a slope needs 3 arrivals to be tested) it took the period nearest
    # the first's, and the mean of the two coarse residuals was half a period off: half of the
    # starts' second arrivals a period off. The coarse estimates' step picks it
    wrong = np.zeros(8, int)
    starts = 200
    for seed in range(starts):
        trk = track.Track(PER, OFF)
        for t, (f, c, s) in enumerate(moving_start(seed, int(0.6 * PER))):
            wrong[t] += trk.step(True, f, c) != s
    assert wrong[1] <= 0.02 * starts, wrong
    assert wrong.sum() <= 0.02 * starts * 8, wrong


def test_a_moving_second_arrival_is_on_its_own_coarse_estimates_period():
    # moving 0.6 P a trigger, the two coarse estimates 0.3 P and -0.4 P off: their step is
    # 0.7 P short, so the second phase unwrapped along it lands a period off, and the mean of
    # the two residuals (0.45 P) does not bring it back; the period nearest its own coarse
    # estimate (0.4 P off) is right
    s0, s1 = 300000, 300000 + int(0.6 * PER)
    trk = track.Track(PER, OFF)
    assert trk.step(True, s0 % PER, s0 - OFF + int(0.3 * PER)) == s0
    assert trk.step(True, s1 % PER, s1 - OFF - int(0.4 * PER)) == s1


def test_a_standing_start_does_not_take_the_coarse_step():
    # standing, coarse noise 4 samples (the beam edge): the phases do not move, so two coarse
    # estimates' difference (0.9 P rms) is not taken as motion: the second arrival is on the
    # period of their mean, as before (tests/test_track.py: the 1/n running mean)
    for seed in range(100):
        rng = np.random.default_rng(seed)
        trk = track.Track(PER, OFF)
        noise = rng.normal(0, 4 * 256, 2).astype(int)
        for t in range(2):
            got = trk.step(True, 300000 % PER, 300000 - OFF + int(noise[t]))
        want = 300000 + int(np.round(noise.sum() / 2 / PER)) * PER
        assert got == want, (seed, got - 300000, noise)


def locked(seed=0, noise=160):
    rng = np.random.default_rng(seed)
    trk = track.Track(PER, OFF)
    for _ in range(40):
        trk.step(True, 300000 % PER, 300000 - OFF + int(rng.normal(0, noise)))
    return trk


def test_a_coarse_estimate_astray_is_not_weighed():
    # var ~(0.1 P)^2 of the coarse estimates, a prediction right with 3 times that variance:
    # weighed, w = 0.75, a coarse estimate 0.85 P off would pull the pick point 0.64 P, into the
    # next period. It is over 4 sigma of both (0.8 P) and within a period: not weighed
    truth = 300000
    trk = locked()
    var = trk.var_q8
    assert 0.5 * (PER // 10) ** 2 < var < 1.5 * (PER // 10) ** 2 and trk.settled
    pv = 3 * var
    assert (0.85 * PER) ** 2 > 16 * (pv + var)  # the case meant
    assert trk.step(True, truth % PER, truth - OFF + int(0.85 * PER), truth, pv) == truth
    assert trk.margin_q8 == PER // 2  # the pick point is the prediction itself


def test_a_prediction_a_period_off_is_still_weighed():
    # the other case beyond 4 sigma: the prediction a period off (a filter that slipped), the
    # coarse estimate right, give or take its noise. 7/8 of a period or more: weighed as
    # before, w = 0.75, the pick point a quarter period from the truth's onset: the truth
    truth = 300000
    for c in (-160, 0, 160):
        trk = locked()
        pv = 3 * trk.var_q8
        assert PER ** 2 > 16 * (pv + trk.var_q8)
        assert trk.step(True, truth % PER, truth - OFF + c, truth + PER, pv) == truth


def test_a_laplace_tailed_coarse_estimate_is_weighed_as_one():
    # the twin's coarse errors are Laplace-tailed (-log p linear in |e| from 1 to 6 sigma); with
    # such errors of sigma 0.15 P and a Gaussian prediction of sigma 0.3 P, over 20000 picks of a
    # settled track: 43 slips, as many as the Bayes pick's (numpy: the period of the largest
    # Laplace x Gaussian likelihood), where weighing the coarse estimate as a Gaussian of its
    # variance (the track before: its point pred + pv / (pv + var) (coarse - pred)) slips 69
    rng = np.random.default_rng(3)
    truth = 300000
    sc, sp = 240, 480
    trk = locked(noise=sc)
    trk.amb_q8, trk.var_q8 = 0, sc * sc  # what it has learnt, made exact for the references
    state = dict(vars(trk))
    slips = bayes = gauss = 0
    ks = np.arange(-2, 3)
    for _ in range(20000):
        vars(trk).update(state)
        c = truth + int(rng.laplace(0, sc / np.sqrt(2)))
        p = truth + int(rng.normal(0, sp))
        slips += trk.step(True, truth % PER, c - OFF, p, sp * sp) != truth
        a = truth + ks * PER
        loglik = -np.abs(c - a) * np.sqrt(2) / sc - (p - a) ** 2 / (2.0 * sp * sp)
        bayes += ks[np.argmax(loglik)] != 0
        gauss += round((p + sp * sp / (sp * sp + sc * sc) * (c - p) - truth) / PER) != 0
    assert slips <= 1.1 * bayes + 3 and slips < 0.75 * gauss, (slips, bayes, gauss)


def test_the_same_integers_on_micropython():
    seqs = [moving_start(seed, int(step * PER)) for seed, step in ((1, 0.6), (2, 1.6), (3, -1.2))]
    rng = np.random.default_rng(5)
    # then a locked track's picks: predictions of random variance, a coarse estimate astray
    # (0.85 P) every 7th arrival, a prediction a period off every 11th
    lock = [(300000 % PER, 300000 - OFF + (int(0.85 * PER) if t % 7 == 6 else
                                           int(rng.normal(0, 160))),
             300000 + (PER if t % 11 == 10 else 0), int(rng.integers(0, 60000)))
            for t in range(60)]

    def run(step, track_):
        out = []
        for seq in seqs:
            trk = track_.Track(PER, OFF)
            out.append([step(trk, f, c, -1, 0) for f, c, _ in seq])
        trk = track_.Track(PER, OFF)
        out.append([step(trk, f, c, p, v) for f, c, p, v in lock])
        return out

    want = run(lambda trk, f, c, p, v: (trk.step(True, f, c, p, v), trk.margin_q8), track)
    got = run_micropython("""
from usloc import track
out = []
for seq in %r:
    trk = track.Track(%d, %d)
    out.append([(trk.step(True, f, c, -1, 0), trk.margin_q8) for f, c, _ in seq])
trk = track.Track(%d, %d)
out.append([(trk.step(True, f, c, p, v), trk.margin_q8) for f, c, p, v in %r])
print(out)
""" % ([[tuple(int(x) for x in a) for a in seq] for seq in seqs], PER, OFF, PER, OFF,
       [tuple(int(x) for x in a) for a in lock]))
    assert got.strip() == str(want)
    # the cases meant happen: a margin of P/2 on a locked pick (the prediction taken alone)
    assert any(m == PER // 2 for _, m in want[-1][10:])


def test_a_slip_the_prediction_followed_is_moved_back_by_the_coarse_estimates():
    # a beacon at the beam's edge (coarse noise 0.29 P, and 0.4 P: the twin's noisiest on the
    # stop-and-go are 0.3-0.34 P), settled on the truth; then a sure outside prediction a period
    # off for 3 arrivals (a filter that slipped), and from then on the track's own last pick
    # (the filter fused it): the coarse estimates, right all along, must move the track back.
    # The short mean chk crosses P/2 and 4.5 of its sigma within a few arrivals, against the
    # variance learnt before the slip: median 3 and 5 arrivals (40 and 32 of 40 within 10). At 6
    # sigma (before) 5 and 17 (33 and 16 of 40; the twin's seed 2 at 12.5 s: 11 arrivals off);
    # learnt from every arrival (the rule before that) the slip widened the variance 2-3 times
    # in as many and chk never got there: the track stayed off until the long mean amb crossed
    # P/2, median 20 arrivals at 0.29 P (6 of 40 within 10)
    truth = 300000
    for sigma, median, within in ((0.29, 4, 1.0), (0.4, 6, 0.7)):
        noise = int(sigma * PER)
        took = []
        for seed in range(40):
            rng = np.random.default_rng(seed)
            trk = track.Track(PER, OFF)
            for _ in range(60):
                trk.step(True, truth % PER, truth - OFF + int(rng.normal(0, noise)))
            assert trk.settled
            last = off = 0
            for t in range(60):
                pred = truth + PER if t < 3 else last
                last = trk.step(True, truth % PER, truth - OFF + int(rng.normal(0, noise)),
                                pred, trk.var_q8 // 4)
                if last != truth:
                    off = t + 1
            took.append(off)
        took = np.array(took)
        assert np.median(took) <= median and np.mean(took <= 10) >= within, (sigma, sorted(took))
