"""batch_dsp repeats usloc.dsp's integers: every field equal, frame by frame."""
import numpy as np
import pytest
from usloc import dsp
from usloc.site import preset

from usloc_desktop.analysis.batch_dsp import Spectrum
from usloc_desktop.twin.world import World

FIELDS = ("peak", "index_q8", "coarse_q8", "fine_q8", "peak2", "floor2", "snr2_q8", "shift",
          "code")


@pytest.fixture(scope="module")
def frames():
    w = World(preset("paper"), seed=11)
    tags = [(-300, -250, 2720), (1500, 750, 2720), (2100, 1250, 2720), (300, 250, 1100),
            (5000, 0, 2720), (900, 500, 2720)]
    return w.frames(1, np.array(tags, dtype=float))


@pytest.mark.parametrize("kw", [dict(step=1, refine="none"), dict(step=62, refine="none"),
                                dict(step=1, refine="parabola"),
                                dict(step=1, refine="phase", phase_offset=-2.7),
                                dict(step=1, refine="edge"),
                                dict(step=1, refine="edge_phase", phase_offset=1.1),
                                dict(step=1, refine="parabola", lo=900, hi=1500),
                                dict(step=1, refine="edge"),
                                dict(step=1, refine="edge_phase", phase_offset=2.4),
                                dict(step=1, refine="edge_phase", phase_offset=2.4,
                                     phase_min_snr_db=20.0),
                                dict(step=1, refine="edge", lo=1470, hi=1500)])
def test_batch_equals_core(frames, kw):
    got = Spectrum(frames).detect(**kw)
    # the rest at each side's own defaults: Spectrum.detect's must be the Detector's
    det = dsp.Detector(**dict((k, kw[k]) for k in ("step", "refine", "phase_offset",
                                                   "phase_min_snr_db") if k in kw))
    for i, f in enumerate(frames):
        r = det.detect(f.tobytes(), kw.get("lo", 0), kw.get("hi", -1))
        assert [getattr(r, k) for k in FIELDS] == [int(getattr(got, k)[i]) for k in FIELDS]


@pytest.mark.parametrize("refine", ["parabola", "phase", "edge", "edge_phase"])
def test_step_needs_refine_none_as_core(frames, refine):
    with pytest.raises(ValueError, match="refine needs step 1"):
        dsp.Detector(step=62, refine=refine)
    with pytest.raises(ValueError, match="refine needs step 1"):
        Spectrum(frames).detect(step=62, refine=refine)
    with pytest.raises(ValueError, match="refine: one of"):
        Spectrum(frames).detect(refine="cubic")


@pytest.mark.parametrize("refine,phase_offset", [("edge_phase", 2.2), ("phase", -1.4)])
def test_tracked_equals_core_tracks(refine, phase_offset):
    # pipelines.Pipeline.arrivals (tracked) against usloc.track.Tracks around
    # usloc.dsp.Detector, frame by frame, each point's 60 repeats one beacon's triggers in turn
    # (the beam edge too, where the track holds the period below phase_min_snr_db)
    from usloc import track
    from usloc_desktop.analysis import pipelines
    s = preset("paper")
    w = World(s, seed=21)
    pl = pipelines.usloc(refine=refine, phase_offset=phase_offset, capture=s.capture)
    det = dsp.Detector(refine=refine, phase_offset=phase_offset)
    weak = locked = 0
    for tag in [(900, 500, 2720), (2100, 1250, 2720), (-300, -250, 2720), (1500, 1250, 2720),
                (2100, 500, 2720)]:
        frames = w.frames(1, np.repeat(np.array(tag, dtype=float)[None], 60, axis=0))
        a = pl.arrivals(pl.spectrum(frames))
        trk = track.Tracks(det, [1])
        core = []
        for f in frames:
            r = trk.detect(1, f.tobytes())
            core.append((r.index_q8, r.code))
            locked += trk.tracks[0].locked
        assert [int(v) for v in a.index_q8] == [c[0] for c in core]
        assert [int(v) for v in a.code] == [c[1] for c in core]
        weak += int(np.sum(a.ok & (a.snr2_q8 < int(256 * 1e3 + 0.5))))
    assert weak >= 100 and locked >= 150  # tracked arrivals under 30 dB, and locks held
