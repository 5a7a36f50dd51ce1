"""The two processing chains the twin compares on the same frames.

paper: the paper's evaluation (section 3). Its eq. (1) takes "the sample with the highest
magnitude", and its Fig. 17 shows distances rastered at one sample (1.38 mm); a search on a
window grid of N/2 = 62 samples alone would raster them at 85 mm and could not give the
2.1 mm std it reports (100 repeats: one 85 mm jump already makes 8.5 mm). So the reading here:
magnitudes every N/2 to find the burst, then the integer argmax at every sample within one step
of it (reading="sample", the default). reading="literal" is the N/2 grid alone, for comparison.
Positions: the paper's three-frame trilateration (eq. 6-23 derived from the coordinates).

usloc: the sliding DFT at every window start, the core's sub-sample refinement, least squares.
Both use usloc.dsp's integers and usloc.solve's fixes (through batch_dsp and batch_solve, checked
equal)."""
import math

import numpy as np
from usloc import track
from usloc.site import CAPTURE_DEFAULTS

from . import batch_solve
from .batch_dsp import Spectrum

# The pipelines' own defaults; the detector's settings (window, bin, SNR thresholds, edge
# fraction) are a site's capture parameters (usloc.site.CAPTURE_DEFAULTS, Pipeline.configure).
PAPER_STEP = 62  # N/2: the paper's grid of window starts
PAPER_READING = "sample"  # "sample" or "literal" (above)
USLOC_REFINE = "edge_phase"
USLOC_TRACK = True  # each beacon's arrivals in turn through a usloc.track.Track
PHASE_REFINES = ("phase", "edge_phase")  # the refinements that use a phase offset


class Pipeline:
    def __init__(self, name, method, refine="none", reading=PAPER_READING,
                 phase_offset=CAPTURE_DEFAULTS["phase_offset"],
                 min_snr_db=CAPTURE_DEFAULTS["min_snr_db"], track=False, capture=None):
        self.name = name
        self.track = track
        self.method = method
        self.refine = refine
        self.reading = reading
        self.phase_offset = phase_offset
        self.beacon_phase_offset = {}  # {beacon id: samples} added to phase_offset (calibration)
        self.window, self.bin = CAPTURE_DEFAULTS["window"], CAPTURE_DEFAULTS["bin"]
        self.min_snr_db = min_snr_db
        self.edge_fraction = CAPTURE_DEFAULTS["edge_fraction"]
        self.phase_min_snr_db = CAPTURE_DEFAULTS["phase_min_snr_db"]
        if capture is not None:
            self.configure(capture)

    def configure(self, capture):
        """The detector settings of a site's capture parameters (window, bin, min_snr_db,
        edge_fraction, phase_min_snr_db), as the tag would run them with that site; the
        refinement and phase offset stay the pipeline's own. Returns self."""
        self.window, self.bin = int(capture["window"]), int(capture["bin"])
        self.min_snr_db = float(capture["min_snr_db"])
        self.edge_fraction = float(capture["edge_fraction"])
        self.phase_min_snr_db = float(capture["phase_min_snr_db"])
        return self

    def spectrum(self, frames):
        """The Spectrum of frames (M, n) with this pipeline's window and bin."""
        return Spectrum(frames, window=self.window, bin=self.bin)

    def describe(self):
        det = {"window": self.window, "bin": self.bin, "min_snr_db": self.min_snr_db}
        if self.name == "paper":
            dsp = "step %d, integer argmax (%s reading)" % (PAPER_STEP, self.reading)
            return dict(det, dsp=dsp, solve=self.method)
        return dict(det, dsp="step 1, refine %s" % self.refine, phase_offset=self.phase_offset,
                    edge_fraction=self.edge_fraction, phase_min_snr_db=self.phase_min_snr_db,
                    track=self.track, solve=self.method)

    def arrivals(self, spectrum, beacon_id=None):
        """batch_dsp.Arrivals for a Spectrum of frames (made with this pipeline's window and bin)
        of one beacon, with `settled` (ok, and the period sure: usloc.track; without a track,
        ok). The phase modes use that beacon's phase offset."""
        if (spectrum.window, spectrum.bin) != (self.window, self.bin):
            raise ValueError("spectrum window/bin %d/%d, pipeline %d/%d"
                             % (spectrum.window, spectrum.bin, self.window, self.bin))
        tracked = self.track and self.refine in PHASE_REFINES
        po = self.phase_offset + self.beacon_phase_offset.get(beacon_id, 0.0)
        if self.name == "paper":
            a = spectrum.detect(step=PAPER_STEP, refine="none", min_snr_db=self.min_snr_db)
            if self.reading != "literal":
                a = spectrum.detect(step=1, refine="none", min_snr_db=self.min_snr_db,
                                    lo=a.peak - PAPER_STEP, hi=a.peak + PAPER_STEP)
        else:
            a = spectrum.detect(step=1, refine=self.refine, min_snr_db=self.min_snr_db,
                                phase_offset=po, edge_fraction=self.edge_fraction,
                                phase_min_snr_db=0.0 if tracked else self.phase_min_snr_db)
        if tracked and self.name != "paper":
            a.index_q8, a.settled = self._tracked(a, po)
        else:
            a.settled = a.ok
        return a

    def _tracked(self, a, phase_offset):
        """The rows as one beacon's triggers in turn, each arrival's period picked by one
        usloc.track.Track as the tag's Tracks.detect does: (index_q8, settled) arrays.
        a: arrivals with the phase of every frame (phase_min_snr_db 0: detect(tracked=True))."""
        per = (a.window << 8) // a.bin
        trk = track.Track(per, int(math.floor(phase_offset * 256 + 0.5)))
        idx = a.index_q8.copy()
        settled = np.zeros(len(idx), dtype=bool)
        for r in range(len(idx)):
            i = trk.step(bool(a.ok[r]), int(a.fine_q8[r]), int(a.coarse_q8[r]))
            if i >= 0:
                idx[r] = i
                settled[r] = trk.settled
        return idx, settled

    def ranges(self, site, beacon_id, frames):
        """(distances_mm, ok, settled) arrays for frames (M, n) of one beacon (or their
        Spectrum), by the site's conversion; settled: ok, and the track sure of the period."""
        spectrum = frames if isinstance(frames, Spectrum) else self.spectrum(frames)
        a = self.arrivals(spectrum, beacon_id)
        return np.asarray(site.distance_mm(beacon_id, a.index), dtype=float), a.ok, a.settled

    def locate(self, site, distances_mm, ok):
        """Fixes for rows of ranges (M, B) in the site's beacon order: (M, 3) xyz and ok (M,).
        The paper solved whatever it measured; usloc drops fixes with a failed arrival."""
        xyz, good = batch_solve.locate(site.positions(), distances_mm, method=self.method)
        if self.name != "paper":
            good &= np.asarray(ok).all(axis=1)
            xyz[~good] = 0.0
        return xyz, good


def paper(capture=None, **kw):
    """capture: a site's capture parameters (Pipeline.configure)."""
    return Pipeline("paper", "three_frame", reading=kw.get("reading", PAPER_READING),
                    capture=capture)


def usloc(refine=USLOC_REFINE, phase_offset=CAPTURE_DEFAULTS["phase_offset"], track=USLOC_TRACK,
          capture=None):
    return Pipeline("usloc", "lsq", refine=refine, phase_offset=phase_offset, track=track,
                    capture=capture)
