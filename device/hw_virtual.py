"""The virtual hardware face (MicroPython unix port): the radio and the ADC are a loopback TCP
connection to the world server of `usloc vboard` (desktop/usloc_desktop/board/world_server.py).

Per trigger the tag sends the 8-byte radio packet and its clock (uint32 us) and reads back the
frame its ADC would have captured. The clock is virtual: it advances by usloc.site.period_us per
capture, so the world places the robot where the real schedule would find it, however fast the
host runs; realtime=True also paces the loop to the wall clock."""
import os
import socket
import struct
import time

from micropython import const

from usloc import site as sitemod

_MASK = const(0x3FFFFFFF)


class VirtualHardware:
    def __init__(self, capture, realtime=False):
        address = os.getenv("USLOC_WORLD")
        if not address:
            raise OSError("USLOC_WORLD is not set: start the board with `usloc vboard`")
        host, port = address.rsplit(":", 1)
        self._addr = socket.getaddrinfo(host, int(port))[0][-1]
        self.period = sitemod.period_us(capture)
        self.realtime = realtime
        self.t_us = 0
        self._req = bytearray(12)
        self._pending = None
        self._wall0 = time.ticks_us()
        self._sock = None
        self._connect()

    def _connect(self):
        s = socket.socket()
        s.connect(self._addr)
        self._sock = s

    def recover(self):
        try:
            self._sock.close()
        except OSError:
            pass
        time.sleep(1)
        self._connect()

    def now_us(self):
        return self.t_us

    def start(self, pkt, buf):
        """Send the trigger (the packet as it would go on the air) and arm the capture."""
        req = self._req
        for i in range(8):
            req[i] = pkt[i]
        struct.pack_into("<L", req, 8, self.t_us)
        self._sock.write(req)
        self._pending = buf

    def wait(self):
        """The armed buffer once its capture is complete (None if the world sent less)."""
        buf = self._pending
        got = self._sock.readinto(buf)
        self.t_us = (self.t_us + self.period) & _MASK
        if self.realtime:
            wall = time.ticks_diff(time.ticks_us(), self._wall0) & _MASK
            ahead = time.ticks_diff(self.t_us, wall)
            if 0 < ahead < 1000000:
                time.sleep_us(ahead)
        return buf if got == len(buf) else None
