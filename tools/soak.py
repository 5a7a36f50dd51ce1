#!/usr/bin/env python3
"""Soak profile: a virtual board (the tag app on the MicroPython unix port, the twin's world)
runs for SECONDS while the host's Monitor reads it; optionally the port is unplugged and
replugged every --unplug-every seconds. Prints one JSON object: fixes, invalid fixes, sequence
gaps, reconnects, parser rejections, and the heap trend from the tag's own status notices
(`status: fixes <n>, invalid <n>, heap used <bytes>, free <bytes>`, every 10 s of its clock).

    .venv/bin/python tools/soak.py 600 --unplug-every 60
"""
import argparse
import json
import os
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "desktop"))


def soak(seconds, unplug_every=0.0, seed=0, notices=0):
    """notices: and on, up to 4 x seconds, until the tag has said that many status notices
    (its clock runs at the host's speed: a slow machine takes longer for its 10 s)."""
    from usloc import site as sitemod
    from usloc_desktop.board.deploy import deploy
    from usloc_desktop.board.monitor import Monitor
    from usloc_desktop.board.vboard import launch

    site = sitemod.preset("paper")
    fixes = []
    status = []

    def on_record(r):
        if r["type"] == "fix":
            fixes.append((r["seq"], r["valid"]))
        elif r["type"] == "notice" and r["message"].startswith("status: "):
            words = [w.strip(",") for w in r["message"].split()]
            status.append(dict(zip(words[1::2][:2] + ["heap_used", "heap_free"],
                                   [int(w) for w in words if w.isdigit()])))
        if notices and len(status) >= notices and time.monotonic() - t0 >= seconds:
            mon.stop = True

    with tempfile.TemporaryDirectory(prefix="usloc-soak-") as tmp:
        board, server = launch(site, os.path.join(tmp, "board"), seed=seed, keep_log=False)
        try:
            deploy(board.device, site, tag_options={}, log=lambda *_: None)
            mon = Monitor(board.device, None, on_record)
            stop = threading.Event()

            def unplugger():
                while unplug_every > 0 and not stop.wait(unplug_every):
                    board.unplug()
                    time.sleep(0.5)
                    board.replug()

            t = threading.Thread(target=unplugger, daemon=True)
            t.start()
            t0 = time.monotonic()
            mon.run(seconds=4 * seconds if notices else seconds, kinds=("fix",))
            stop.set()
            wall = time.monotonic() - t0
        finally:
            board.close()
            server.close()
    gaps = sum(1 for (a, _), (b, _) in zip(fixes, fixes[1:]) if b != (a + 1) & 0xFFFF)
    used = [s["heap_used"] for s in status]
    half = len(used) // 2
    return {"seconds": round(wall, 1), "fixes": len(fixes),
            "invalid_fixes": sum(1 for _, v in fixes if not v), "sequence_gaps": gaps,
            "reconnects": mon.reconnects, "bad_checksum": mon.parser.bad_checksum,
            "bad_format": mon.parser.bad_format, "status_notices": len(status),
            "heap_used_first": used[0] if used else None,
            "heap_used_last": used[-1] if used else None,
            "heap_used_max": max(used) if used else None,
            # mean of the second half minus the first: ~0 when nothing leaks
            "heap_trend_bytes": (round(sum(used[half:]) / (len(used) - half)
                                       - sum(used[:half]) / half) if half else None)}


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("seconds", type=float)
    p.add_argument("--unplug-every", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    if not 0 < a.seconds < 1e7 or not 0 <= a.unplug_every < 1e7:
        p.error("seconds > 0, --unplug-every >= 0")
    print(json.dumps(soak(a.seconds, a.unplug_every, a.seed), indent=1))


if __name__ == "__main__":
    main()
