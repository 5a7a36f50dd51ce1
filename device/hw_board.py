"""The board's hardware face (NUCLEO_G474RE, PYBV11): the nRF24L01 sends the trigger, the
`adccap` C module (firmware/adccap) captures the frame by timer-triggered ADC + DMA.

The capture runs in the background after start(), so the controller processes the previous
frame meanwhile; wait() returns when the DMA has filled the buffer. Pins come from tag.json
"board": {"spi", "cs", "ce", "adc"}."""
import time

from machine import SPI, Pin

import nrf24
from usloc import radio

_TIMEOUT_MS = 100


class BoardHardware:
    def __init__(self, capture, pins):
        import adccap

        if capture["ts_us"] != adccap.PERIOD_US:
            raise ValueError("capture.ts_us must be %d us on this board" % adccap.PERIOD_US)
        self.t0_us = int(capture["t0_us"])
        self._adccap = adccap
        adccap.init(Pin(pins["adc"]))
        spi = SPI(pins["spi"], baudrate=8000000, polarity=0, phase=0)
        self.radio = nrf24.Trigger(spi, Pin(pins["cs"]), Pin(pins["ce"]), radio.CHANNEL,
                                   radio.ADDRESS)
        self._buf = None

    def now_us(self):
        return time.ticks_us()

    def recover(self):
        time.sleep_ms(100)

    def start(self, pkt, buf):
        # The CE edge that sends the trigger and the capture timer's start are one instant:
        # adccap raises CE itself (mark=), so sample k is at CE + t0 + 4 k us exactly.
        self.radio.load(pkt)
        self._adccap.start(buf, self.t0_us, mark=self.radio.ce)
        self.radio.end_pulse()
        self._buf = buf

    def wait(self):
        """The armed buffer once captured; None if the capture or the radio failed (overrun,
        DMA error, timeout: adccap.status() counts them)."""
        state = self._adccap.wait(_TIMEOUT_MS)
        return self._buf if state == self._adccap.DONE and self.radio.sent() else None
