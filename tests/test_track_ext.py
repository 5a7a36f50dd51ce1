"""usloc.track with an outside prediction (usloc.fuse's predicted arrival, device/tag.py): a
locked track takes the period nearest it when it is sure, weighs it against the frame's coarse
estimate by their variances when it is not, and without one behaves exactly as before."""
import numpy as np

from usloc import track

PER = 1600  # samples x 256
OFF = 560


def locked(seed=0, n=40, truth=300000, noise=256):
    rng = np.random.default_rng(seed)
    trk = track.Track(PER, OFF)
    for _ in range(n):
        trk.step(True, truth % PER, truth - OFF + int(rng.normal(0, noise)))
    return trk


def test_a_sure_outside_prediction_picks_its_period():
    truth = 300000
    for k in (-1, 1):
        trk = locked()
        assert trk.settled and trk.step(True, truth % PER, truth - OFF) == truth
        # the robot's motion (all beacons) says one period on: with variance 0 the pick follows
        # it, though the track's own prediction and the coarse estimate say otherwise
        got = trk.step(True, truth % PER, truth - OFF, truth + k * PER, 0)
        assert got == truth + k * PER


def test_an_unsure_outside_prediction_gives_way_to_the_coarse_estimate():
    # prediction a period off with a variance of (8 periods)^2: the coarse estimates' mean
    # (variance ~(1 sample)^2) decides, as it does alone
    truth = 300000
    trk = locked()
    got = trk.step(True, truth % PER, truth - OFF, truth + PER, (8 * PER) ** 2)
    assert got == truth


def test_no_outside_prediction_is_the_track_alone():
    rng = np.random.default_rng(3)
    a, b = track.Track(PER, OFF), track.Track(PER, OFF)
    for t in range(300):
        s = 300000 + 40 * t  # moving
        c = s - OFF + int(rng.normal(0, 3 * 256))
        assert a.step(True, s % PER, c) == b.step(True, s % PER, c, -1, 12345)


def test_the_margin_is_the_picks_distance_to_the_period_boundary():
    # a sure prediction (variance 0: the pick point is the prediction) d from the truth's phase
    # onset: the pick is the truth while |d| < P/2, its margin P/2 - |d|; the tag fuses a range
    # of margin under P/6 as ambiguous (device/tag.py)
    truth = 300000
    for d, margin in ((0, PER // 2), (160, PER // 2 - 160), (-700, PER // 2 - 700),
                      (790, 10)):
        trk = locked()
        assert trk.step(True, truth % PER, truth - OFF, truth + d, 0) == truth
        assert trk.margin_q8 == margin, (d, trk.margin_q8)
    trk = locked()
    trk.step(True, truth % PER, truth - OFF)  # no outside prediction: its own, pulled
    assert abs(trk.margin_q8 - PER // 2) < 64


def test_a_prediction_that_followed_a_slip_is_moved_back():
    # the outside prediction a period on for good (a filter that took a slipped range and now
    # picks the next periods by it), sure: the picks follow it, the coarse estimates say a period
    # less. One frame's residual beyond 4 of its sigma (the quiet coarse estimates), or their
    # short mean beyond half a period (the noisy ones), within a few arrivals: that arrival moves
    # back (moved = -1; the tag then fuses it ungated, which brings the filter back: here the
    # prediction is right from then on) and no arrival after it is off
    truth = 300000
    rng = np.random.default_rng(4)
    for noise in (64, 512):  # the coarse estimates' sigma: a quarter of a sample, and 2 samples
        trk = locked(noise=noise)
        err, moved = [], []
        for t in range(12):
            pred = truth if -1 in moved else truth + PER
            c = truth - OFF + int(rng.normal(0, noise))
            err.append(trk.step(True, truth % PER, c, pred, 0) - truth)
            moved.append(trk.moved)
        first = moved.index(-1)
        assert first <= 6 and moved.count(-1) == 1 and not any(moved[first + 1:]), (noise, moved)
        assert err[:first] == [PER] * first and err[first:] == [0] * (12 - first), err


def test_margin_and_moves_are_the_same_integers_on_micropython():
    from conftest import run_micropython

    rng = np.random.default_rng(9)
    # predictions of random variance, from 50 to 59 sure and a period off (moves follow)
    seq = [(300000 % PER, 300000 - OFF + int(rng.normal(0, 300)),
            300000 + (PER if 50 <= t < 60 else int(rng.normal(0, 400))),
            0 if 50 <= t < 60 else int(rng.integers(0, 90000))) for t in range(120)]
    trk = track.Track(PER, OFF)
    want = []
    for f, c, p, v in seq:
        want.append((trk.step(True, f, c, p, v), trk.margin_q8, trk.moved))
    got = run_micropython("""
from usloc import track
trk = track.Track(%d, %d)
out = []
for f, c, p, v in %r:
    out.append((trk.step(True, f, c, p, v), trk.margin_q8, trk.moved))
print(out)
""" % (PER, OFF, seq))
    assert got.strip() == str(want)
    assert any(m for _, _, m in want)  # a move made


def acquire(seed, pred_sd_q8, coarse_sd_q8=768, step_q8=7680, n=5, var_q16=None):
    """A beacon taken up again by a tag moving 1 m/s along it (30 samples a trigger): n
    arrivals with coarse estimates coarse_sd_q8 rms off (768: 3 samples, the beam edge) and an
    outside prediction pred_sd_q8 rms off handed at variance var_q16 (its own, if None; -1
    pred_sd_q8: none). Returns (the track's arrivals - truth, the periods a placing picks: the
    one nearest pred + w (coarse - pred), w = v / (v + (P/4)^2), in floats)."""
    rng = np.random.default_rng(seed)
    trk = track.Track(PER, OFF)
    got, want = [], []
    for t in range(n):
        s = 300000 + step_q8 * t
        c = s - OFF + int(rng.normal(0, coarse_sd_q8))
        e = int(rng.normal(0, max(pred_sd_q8, 1)))
        v = pred_sd_q8 ** 2 if var_q16 is None else var_q16
        if pred_sd_q8 < 0:
            got.append(trk.step(True, s % PER, c) - s)
        else:
            got.append(trk.step(True, s % PER, c, s + e, v) - s)
        d = c + OFF - s - e  # coarse - prediction; beyond 4 sigma of both: astray, not weighed
        both = v + (PER / 4) ** 2
        point = e + (0.0 if abs(d) > 4 * np.sqrt(both) else v / both * d)
        want.append(int(np.floor(point / PER + 0.5)) * PER)
    return got, want


def test_an_acquiring_track_takes_a_sure_predictions_periods():
    # a running filter's prediction 1 mm rms off (190 of samples x 256) places each of the
    # acquisition's 5 arrivals, weighed with the frame's coarse estimate (3 samples rms): on
    # the true period every time; the coarse estimates alone put a start in motion a period
    # off often
    alone = placed = 0
    for seed in range(200):
        got, want = acquire(seed, 190)
        assert got == want, seed
        placed += np.count_nonzero(got)
        alone += np.count_nonzero(acquire(seed, -1)[0])
    print("arrivals a period off in 200 x 5: alone %d, placed %d" % (alone, placed))
    assert placed == 0 and alone > 100
    # a prediction 2 mm rms off (400, handed at its variance: w 1/2): some picks a period off,
    # the same ones as the float reference's
    off = 0
    for seed in range(200):
        got, want = acquire(seed, 400)
        assert got == want, seed
        off += np.count_nonzero(want)
    assert off > 20, off


def test_an_unsure_prediction_leaves_the_acquisition_to_the_coarse_estimates():
    # handed at a variance of (P/3)^2 or more, the prediction places nothing: the acquisition is
    # the coarse estimates' alone, arrival for arrival
    for seed in range(20):
        got = acquire(seed, 190, var_q16=(PER // 3) ** 2)[0]
        assert got == acquire(seed, -1)[0]


def test_a_sure_prediction_starts_the_acquisition_again():
    # two arrivals gathered without a prediction (their coarse estimates a period long), then a
    # sure one: the acquisition starts over from that arrival, on the prediction's period
    trk = track.Track(PER, OFF)
    s = 300000
    for _ in range(2):
        assert trk.step(True, s % PER, s - OFF + PER) == s + PER
    assert trk.step(True, s % PER, s - OFF + PER, s + 100, 100 ** 2) == s
    assert trk.count == 1 and not trk.locked
    for _ in range(4):
        assert trk.step(True, s % PER, s - OFF, s, 100 ** 2) == s
    assert trk.locked and trk.step(True, s % PER, s - OFF) == s


def test_a_placed_arrival_has_a_margin_and_a_coarse_estimate_astray_is_not_weighed():
    s = 300000
    # the prediction 700 from the truth, sure: the truth's period, 100 from the boundary (the tag
    # fuses a pick under P/6 from it as ambiguous, as a locked one)
    trk = track.Track(PER, OFF)
    assert trk.step(True, s % PER, s - OFF, s + 700, 0) == s and trk.margin_q8 == 100
    # a coarse estimate 1.6 periods off a prediction of sd 400: beyond 4 sigma of both, not
    # weighed (weighed at 1/2 it would put the arrival a period on)
    trk = track.Track(PER, OFF)
    assert trk.step(True, s % PER, s - OFF + 2560, s + 178, 400 ** 2) == s
