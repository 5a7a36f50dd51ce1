"""Read a tag's record stream: validate, log, plot; survive unplugging and resets.

The port is read with pyserial; stream.StreamParser keeps only records whose checksum holds
(the rest is counted) and finds the next record after any garbage. Every record goes to the log
at once and the log is flushed per record, so an unplug, a reset or a crash of the monitor loses
nothing already received. After the port goes away the monitor reopens it by name until it
comes back; bytes of a record torn by the unplug are rejected like any other garbage."""
import csv
import json
import threading
import time

from . import stream

CSV_FIELDS = ("rx_time", "type", "t_ms", "seq", "valid", "reason", "settled", "x_mm", "y_mm",
              "z_mm", "residual_mm", "beacons", "level", "message", "state", "epoch_us",
              "vx_mm_s", "vy_mm_s", "vz_mm_s", "sx_mm", "sy_mm", "sz_mm", "rxy", "used", "gated")


class Log:
    """JSONL (one record a line, as decoded) or CSV (CSV_FIELDS; beacons as id:mm|reason;...)."""

    def __init__(self, path, fmt=None):
        self.fmt = fmt or ("csv" if path.endswith(".csv") else "jsonl")
        self.f = open(path, "a", newline="")
        self._csv = None
        if self.fmt == "csv":
            self._csv = csv.DictWriter(self.f, CSV_FIELDS, extrasaction="ignore")
            if self.f.tell() == 0:
                self._csv.writeheader()

    def write(self, rec):
        if self._csv is None:
            self.f.write(json.dumps(rec, sort_keys=True) + "\n")
        else:
            row = dict(rec)
            if "beacons" in rec:
                row["beacons"] = ";".join(
                    "%d:%s" % (b["id"], b["distance_mm"] if b["distance_mm"] is not None
                               else b.get("reason", "")) for b in rec["beacons"])
            self._csv.writerow(row)
        self.f.flush()

    def close(self):
        self.f.close()


class Plot:
    """The tag's track over the beacon map (matplotlib, only where a display exists)."""

    def __init__(self, site, trail=300):
        import matplotlib.pyplot as plt

        self.plt = plt
        plt.ion()
        self.fig, self.ax = plt.subplots()
        # the beacons in the frame of the records (site map.records "floor": the map frame)
        at = [site.to_map(*b.xyz()) if site.records == "floor" else b.xyz()
              for b in site.beacons]
        self.ax.plot([p[0] for p in at], [p[1] for p in at], "k^", label="beacons")
        for b, p in zip(site.beacons, at):
            self.ax.annotate(str(b.id), p[:2])
        (self.line,) = self.ax.plot([], [], "b.", ms=2, label="least squares")
        (self.kline,) = self.ax.plot([], [], "r-", lw=0.8, label="filter")
        self.ax.set_aspect("equal")
        self.ax.set_xlabel("x mm")
        self.ax.set_ylabel("y mm")
        self.ax.legend(loc="upper right")
        self.trail = trail
        self.xs, self.ys = [], []
        self.kx, self.ky = [], []
        self._shown = 0.0

    def add(self, rec):
        if rec["type"] == "fix" and rec["valid"]:
            self.xs = (self.xs + [rec["x_mm"]])[-self.trail:]
            self.ys = (self.ys + [rec["y_mm"]])[-self.trail:]
        if rec["type"] == "filtered" and rec["running"]:
            self.kx = (self.kx + [rec["x_mm"]])[-self.trail:]
            self.ky = (self.ky + [rec["y_mm"]])[-self.trail:]
        if time.monotonic() - self._shown > 0.2:
            self.line.set_data(self.xs, self.ys)
            self.kline.set_data(self.kx, self.ky)
            self.ax.relim()
            self.ax.autoscale_view()
            self.plt.pause(0.001)
            self._shown = time.monotonic()


class Monitor:
    def __init__(self, port, log=None, on_record=None, baud=115200):
        self.port = port
        self.log = log
        self.on_record = on_record
        self.baud = baud
        self.parser = stream.StreamParser()
        self.received = 0
        self.reconnects = 0
        self.stop = False
        self.connected = threading.Event()  # set while the port is open

    def _open(self, end=None):
        """The port, reopened until it opens, stop is set or the monotonic deadline `end`."""
        import serial

        self.connected.clear()
        while not self.stop and (end is None or time.monotonic() < end):
            try:
                # opening drops what the port held before (pyserial flushes its input)
                s = serial.Serial(self.port, self.baud, timeout=0.1)
                self.connected.set()
                return s
            except (serial.SerialException, OSError):
                time.sleep(0.2)
        return None

    def run(self, count=None, seconds=None, kinds=("fix",), first_s=None):
        """Until `count` records of `kinds`, `seconds`, or stop; returns the records of kinds.
        first_s: or until first_s pass without the first of them (an app that never started)."""
        import serial

        start = time.monotonic()
        end = None if seconds is None else start + seconds
        got = []
        s = self._open(end)
        while s is not None and not self.stop:
            now = time.monotonic()
            if (end is not None and now > end) or (first_s is not None and not got
                                                   and now - start > first_s):
                break
            try:
                data = s.read(4096)
            except (serial.SerialException, OSError):  # unplugged: keep what we have, reopen
                s.close()
                self.reconnects += 1
                s = self._open(end)
                continue
            if self._take(data, got, count, kinds):
                break
        if s is not None:
            s.close()
        return got

    def _take(self, data, got, count, kinds):
        """Each record of data logged and handed on, those of kinds into got, up to the count-th
        (the rest of this read is after the run's end); True once got holds count."""
        for rec in self.parser.feed(data):
            rec["rx_time"] = round(time.time(), 3)
            self.received += 1
            if self.log:
                self.log.write(rec)
            if self.on_record:
                self.on_record(rec)
            if rec["type"] in kinds:
                got.append(rec)
                if len(got) == count:
                    return True
        return False

    def summary(self):
        p = self.parser
        return ("monitor: %d records, %d bad checksums, %d bad records, %d garbage bytes, "
                "%d reconnects" % (self.received, p.bad_checksum, p.bad_format, p.garbage_bytes,
                                   self.reconnects))
