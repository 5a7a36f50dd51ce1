"""Runs on MicroPython (the unix port), started by bench/dsp.py: `micropython mp_dsp.py FRAMES N`
with FRAMES a file of 2700-byte frames and N the frames the baseline runs on. Prints
us_usloc us_baseline heap_bytes peak_diff n_baseline.

The baseline is the paper's processing done naively at every position: what usloc's
O(1)-per-sample integer recurrence replaces."""
import gc
import math
import sys
import time

from usloc import dsp

FRAMES = sys.argv[1]
BASELINE_FRAMES = int(sys.argv[2])

def baseline(frame, n=2700, nw=125, k=20):
    c = [math.cos(2 * math.pi * k * m / nw) for m in range(nw)]
    s = [math.sin(2 * math.pi * k * m / nw) for m in range(nw)]
    best = 0.0
    at = 0
    for i in range(n - nw + 1):
        re = 0.0
        im = 0.0
        for m in range(nw):
            v = frame[i + m]
            re += v * c[m]
            im += v * s[m]
        mag = re * re + im * im
        if mag > best:
            best = mag
            at = i
    return at

with open(FRAMES, "rb") as f:
    data = f.read()
frames = [data[i:i + 2700] for i in range(0, len(data), 2700)]
det = dsp.Detector(refine="edge_phase")
for fr in frames:  # warm up: tables, caches
    det.detect(fr)
t = time.ticks_us()
for fr in frames:
    det.detect(fr)
us_usloc = time.ticks_diff(time.ticks_us(), t) / len(frames)


def heap_per_frame(det, frames):
    # in a function: a module-level name made inside the window would grow the globals dict
    gc.collect()
    gc.disable()
    a0 = gc.mem_alloc()
    for fr in frames:
        det.detect(fr)
    a1 = gc.mem_alloc()
    gc.enable()
    return (a1 - a0) / len(frames)


heap = heap_per_frame(det, frames)
nb = min(len(frames), BASELINE_FRAMES)
t = time.ticks_us()
peaks = [baseline(fr) for fr in frames[:nb]]
us_base = time.ticks_diff(time.ticks_us(), t) / nb
diff = max(abs(p - det.detect(fr).peak) for p, fr in zip(peaks, frames))
print(us_usloc, us_base, heap, diff, nb)
