"""DSP benchmark on the MicroPython unix port: usloc's sliding viper detector against a
paper-faithful baseline (a fresh 125-point single-bin DFT at every window position, plain
Python floats), on the same twin frames, in one MicroPython process. Also CPython's time for the
same usloc source (plain Python there) and the detector's heap use per frame."""
import os
import subprocess
import tempfile

import usloc

from ..board.vboard import micropython_path

SHARED = os.path.dirname(os.path.dirname(os.path.abspath(usloc.__file__)))
MP_SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "mp_dsp.py")


def twin_frames(count):
    """`count` frames from the twin at the paper's grid points, cycling over the three beacons."""
    from usloc import site as site_mod
    from usloc_desktop.twin.world import World

    s = site_mod.preset("paper")
    w = World(s, seed=1)
    out = []
    for k in range(count):
        name, x, y = s.grid[(7 * k) % len(s.grid)]
        out.append(w.frame(s.beacons[k % 3].id, (x, y, s.plane_z_mm)))
    return out


def run(args):
    import time
    from usloc import dsp

    frames = twin_frames(max(3, args.frames))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "frames.bin")
        with open(path, "wb") as f:
            f.write(b"".join(frames))
        p = subprocess.run([micropython_path(), "-X", "heapsize=8M", MP_SCRIPT, path, "3"],
                           capture_output=True, text=True, timeout=600,
                           env=dict(os.environ, MICROPYPATH=SHARED))
    if p.returncode:
        raise RuntimeError("micropython: " + p.stderr.strip()[-500:])
    us_usloc, us_base, heap, diff, nb = (float(v) for v in p.stdout.split())
    det = dsp.Detector(refine="edge_phase")
    t = time.perf_counter()
    for fr in frames:
        det.detect(fr)
    us_cpython = (time.perf_counter() - t) / len(frames) * 1e6
    return {
        "dsp_us_per_frame_usloc": round(us_usloc, 1),
        "dsp_us_per_frame_baseline": round(us_base, 1),
        "dsp_speedup": round(us_base / us_usloc, 1),
        "dsp_heap_bytes_per_frame": heap,
        # both find the same peak but for ties on the flat top of a burst's magnitude
        "dsp_baseline_peak_max_diff_samples": int(diff),
        "dsp_baseline_frames": int(nb),
        "dsp_us_per_frame_cpython_plain": round(us_cpython, 1),
        "dsp_frames": len(frames),
    }
