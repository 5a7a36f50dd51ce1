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
