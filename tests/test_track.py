"""usloc.track: carrier-phase tracking picks the right 40 kHz period where a lone frame's coarse
estimate is too noisy to, by the running mean of many, follows a moving tag, corrects a wrong
lock, and recovers from a jump.
The arrivals are synthesized here: a true onset per trigger, its phase exact modulo one period,
a coarse estimate with Gaussian noise, as usloc.dsp delivers them."""
import numpy as np

from conftest import run_micropython
from usloc import track

PER = 1600  # one period of 40 kHz at 250 kS/s, samples x 256
OFF = 560  # the shape offset phase onset - coarse estimate, samples x 256 (2.19 samples)


def run(truth_q8, coarse_noise_q8, seed=0, coarse_bias_q8=None, track_=None):
    """The track's arrivals minus the truth, samples x 256 (0: the right period)."""
    rng = np.random.default_rng(seed)
    trk = track_ or track.Track(PER, OFF)
    out = []
    for t, s in enumerate(truth_q8):
        coarse = int(s) - OFF + int(rng.normal(0, coarse_noise_q8))
        if coarse_bias_q8 is not None:
            coarse += int(coarse_bias_q8[t])
        out.append(trk.step(True, int(s) % PER, coarse))
    return np.array(out) - np.asarray(truth_q8)


def test_static_low_snr_keeps_the_period():
    # coarse std 4 samples (the twin at 25 dB SNR): a lone frame slips a period ~45 % of the time
    err = run(np.full(400, 300000), 4 * 256, seed=1)
    lone = np.abs(np.random.default_rng(1).normal(0, 4 * 256, 400)) > PER / 2
    assert lone.mean() > 0.3
    assert np.count_nonzero(err[30:]) == 0  # every arrival on its true period


def test_a_cold_start_picks_the_period_of_the_running_mean():
    # what carrier smoothing promises: arrival n takes the period nearest the mean of the first
    # n coarse estimates (the 1/n weighting up to `settle`), so a standing tag's slips die out
    # as 1/sqrt(n). Reference: that mean in numpy, over 300 cold starts.
    n = 16
    same = slips = ideal = lone = 0
    for seed in range(300):
        noise = np.random.default_rng(seed).normal(0, 4 * 256, n).astype(int)
        want = np.round(np.cumsum(noise) / np.arange(1, n + 1) / PER) * PER
        err = run(np.full(n, 300000), 4 * 256, seed=seed)
        same += np.count_nonzero(err == want)
        slips += np.count_nonzero(err)
        ideal += np.count_nonzero(want)
        lone += np.count_nonzero(np.round(noise / PER))
    # the same choice for most; the rest are acquisitions whose line through 5 estimates had a
    # slope over three times its noise by chance, taken as motion (the price of locking on a
    # moving tag)
    print("same %d of %d, slips %d, ideal mean %d, lone frames %d"
          % (same, 300 * n, slips, ideal, lone))
    assert same >= 0.93 * 300 * n
    assert slips < 1.25 * ideal and ideal < 0.3 * lone


def test_follows_a_moving_tag():
    # 1 m/s towards the beacon, a fix every 41 ms: 41 mm = 30 samples per trigger
    truth = 3000000 - np.arange(300) * 30 * 256  # (indices stay positive: -1 means "no arrival")
    err = run(truth, 2 * 256, seed=2)
    assert np.count_nonzero(err[20:]) == 0


def test_follows_a_circling_tag():
    # the range of a tag circling near a beacon swings: 10 samples (14 mm) over 28 triggers, an
    # acceleration of 0.5 sample/trigger^2 at the turns (a robot at 0.5 m/s on a 0.3 m circle
    # sees up to ~0.4); coarse 1.5 samples rms (32 dB), 0.5 sample of trigger jitter
    slips = 0
    for seed in range(10):
        rng = np.random.default_rng(seed)
        trk = track.Track(PER, OFF)
        for t in range(300):
            s = int(300000 + 10 * 256 * np.sin(2 * np.pi * t / 28)) + int(rng.normal(0, 128))
            i = trk.step(True, s % PER, s - OFF + int(rng.normal(0, 1.5 * 256)))
            slips += t >= 20 and i != s
    assert slips < 0.01 * 10 * 280  # an alpha-beta with beta 1/4 lagged into slips: ~50 %


def test_a_wrong_lock_is_moved_back():
    # the first 5 coarse estimates read one period long: the lock takes the wrong period, and
    # the later (right) ones move it back: here the first locked pick already, weighed towards
    # them; at the latest once the running mean passes half a period (the mean of 11)
    bias = np.where(np.arange(200) < 5, PER, 0)
    err = run(np.full(200, 300000), 64, seed=3, coarse_bias_q8=bias)
    assert err[4] == PER  # locked one period off
    assert np.count_nonzero(err[11:]) == 0


def test_a_jolt_is_caught_by_the_coarse_estimates():
    # the tag jolts for good. 4 samples (5.5 mm): the pick nearest the prediction lands a
    # period short, and the steady coarse estimate (0.25 sample noise here) does not pull it:
    # over 4 sigma of both yet within a period, it is taken as a coarse estimate astray (2-3 %
    # of them in motion, 5-8 mm; a robot does not jump 5 mm in one trigger). 10 samples
    # (14 mm): the coarse pulls the pick, a whole period off at 4 sigma, held out. Either way
    # the second such is a slip, and the track moves at once (the mean alone would take ~20
    # arrivals)
    for jolt, wrong in ((4, 1), (10, 1)):
        truth = np.where(np.arange(120) < 60, 300000, 300000 + jolt * 256)
        trk = track.Track(PER, OFF)
        err = run(truth, 64, seed=6, track_=trk)
        assert np.count_nonzero(err[:60]) == 0 and trk.settled and trk.locked
        assert np.all(err[60:60 + wrong] == -PER) and np.count_nonzero(err[60 + wrong:]) == 0


def test_coarse_estimates_half_a_period_long_for_a_while_are_no_slip():
    # a spot where one beacon's coarse estimates read 0.55 P long for 8 arrivals (the twin's
    # stop-and-go, seed 3 at 7.45 s: +4.5 mm for 0.3 s braking into a corner, its coarse noise
    # 0.13 P). Each is over 4 sigma and rounds to a period, but a track moved by that period
    # would leave them 0.45 P off the other way: a slip leaves them within P/4 of a period. 40
    # runs: 2 with an arrival off, 6 arrivals in all; taken as slips (k alone), 21 runs and 125
    # arrivals (the move, then the mean amb drags the track back over ~10 arrivals)
    noise = int(0.13 * PER)
    truth = 300000
    runs = slips = 0
    for seed in range(40):
        rng = np.random.default_rng(seed)
        trk = track.Track(PER, OFF)
        off = 0
        for t in range(100):
            bias = int(0.55 * PER) if 60 <= t < 68 else 0
            i = trk.step(True, truth % PER, truth - OFF + bias + int(rng.normal(0, noise)))
            off += t >= 40 and i != truth
        runs += off > 0
        slips += off
    assert runs <= 4 and slips <= 15, (runs, slips)


def test_settled_only_when_the_period_is_sure():
    # coarse std 4 samples: a lone frame slips ~45 % of the time, a cold start ~1.6 times in 60
    # triggers; settled arrivals (the mean 3 standard errors inside its period) almost never
    settled = slips = settled_slips = 0
    for seed in range(300):
        rng = np.random.default_rng(seed)
        trk = track.Track(PER, OFF)
        for t in range(60):
            s = 300000 + int(rng.normal(0, 128))  # 0.5 sample of trigger jitter
            i = trk.step(True, s % PER, s - OFF + int(rng.normal(0, 4 * 256)))
            slips += i != s
            settled += trk.settled
            settled_slips += trk.settled and i != s
    assert slips > 300 and settled > 0.5 * 300 * 60
    assert settled_slips <= 2


def test_a_jump_drops_the_lock_and_it_locks_again():
    truth = np.where(np.arange(200) < 100, 300000, 300000 + 10 * PER)
    err = run(truth, 256, seed=4)
    assert np.count_nonzero(err[20:100]) == 0 and np.count_nonzero(err[120:]) == 0
    # the arrivals after the jump, while the lock is dropped: the settled track's pick stands
    # for the first (an outlier is likelier), then coarse estimates this steady (1 sample) are
    # sure the track is wrong, and each gives its own frame's pick
    assert err[100] == -10 * PER and np.count_nonzero(err[101:103]) == 0


def test_wild_coarse_estimates_at_the_beam_edge_keep_the_track():
    # 4 samples of coarse noise; one estimate 2.2 periods (13.75 samples) out, over two periods
    # but within 4 sigma of the spread: no sure sign the track is wrong. Then one 3 periods out,
    # past 4 sigma, but the track is settled: an outlier is likelier than its loss. Both times
    # the track's own period stands and the lock holds.
    rng = np.random.default_rng(7)
    trk = track.Track(PER, OFF)
    wild = {60: int(2.2 * PER), 70: 3 * PER}
    err = []
    for t in range(80):
        s = 300000
        coarse = s - OFF + wild.get(t, int(rng.normal(0, 4 * 256)))
        if t == 60:
            assert 4 * PER * PER < wild[t] ** 2 < 16 * trk.var_q8  # the cases meant
        if t == 70:
            assert wild[t] ** 2 > 16 * trk.var_q8 and trk.settled
        err.append(trk.step(True, s % PER, coarse) - s)
    assert np.count_nonzero(err[40:]) == 0 and trk.locked


def test_a_failed_arrival_gives_none_and_three_drop_the_lock():
    trk = track.Track(PER, OFF)
    run(np.full(10, 300000), 256, track_=trk)
    assert trk.locked
    assert trk.step(False, 0, 0) == -1 and trk.locked
    trk.step(False, 0, 0)
    trk.step(False, 0, 0)
    assert not trk.locked and trk.count == 0 and not trk.settled


def test_the_same_integers_on_micropython():
    rng = np.random.default_rng(5)
    seq = [(int(v) % PER, int(v) - OFF + int(rng.normal(0, 900)))
           for v in 300000 + np.cumsum(rng.integers(-300, 300, 150))]
    trk = track.Track(PER, OFF)
    want = [trk.step(True, f, c) for f, c in seq]
    got = run_micropython("""
from usloc import track
trk = track.Track(%d, %d)
print([trk.step(True, f, c) for f, c in %r])
""" % (PER, OFF, seq))
    assert got.strip() == str(want)


def test_tracks_per_beacon():
    from usloc import dsp
    from synth import burst
    frame = bytes(burst(1200.3, amp=40, noise_lsb=1))
    plain = track.Tracks(dsp.Detector(refine="edge"), [1, 2])
    assert plain.tracks == [None, None]
    assert plain.detect(1, frame).index_q8 == dsp.Detector(refine="edge").detect(frame).index_q8
    assert plain.settled  # no period to be unsure of
    tr = track.Tracks(dsp.Detector(refine="edge_phase"), [1, 2])
    for _ in range(6):
        r = tr.detect(1, frame)
    assert tr.tracks[0].locked and not tr.tracks[1].locked
    assert abs(r.index - 1200.3) < 0.25 and tr.settled
    tr.detect(2, frame)
    assert not tr.settled  # beacon 2's first arrival: its period a guess
    tr.detect(1, bytes(128 for _ in frame))  # no arrival in the frame
    assert not tr.settled
    tr.keep_only([1, 9], 2)
    assert tr.tracks[0].locked
    tr.keep_only([2, 9], 2)  # beacon 1 left out of a fix: its track starts over
    assert not tr.tracks[0].locked and tr.tracks[0].count == 0
