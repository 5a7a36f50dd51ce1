"""The board's hardware face (NUCLEO_G474RE, PYBV11, and the emulated Cortex-M4F): the radio
sends the trigger, the `adccap` C module captures the frame.

On a board the radio is the nRF24L01 (nrf24.py) and adccap (firmware/adccap) captures by
timer-triggered ADC + DMA. On the emulated board (MicroPython's qemu port, sys.platform "qemu":
firmware/qemu) the firmware's `emuradio` module stands in for the radio and its adccap takes the
frame from the world server over the board's second UART; both are called the same way here.

The capture runs in the background after start(), so the controller processes the previous
frame meanwhile; wait() returns when the frame is complete. Pins come from tag.json
"board": {"spi", "cs", "ce", "adc"}."""
import sys
import time

_TIMEOUT_MS = 100


def _radio_and_adc(pins):
    """(the trigger radio, the ADC input): load(pkt), ce (the mark), end_pulse(), sent()."""
    if sys.platform == "qemu":
        import emuradio

        return emuradio, pins["adc"]
    from machine import SPI, Pin

    import nrf24
    from usloc import radio

    spi = SPI(pins["spi"], baudrate=8000000, polarity=0, phase=0)
    return (nrf24.Trigger(spi, Pin(pins["cs"]), Pin(pins["ce"]), radio.CHANNEL, radio.ADDRESS),
            Pin(pins["adc"]))


class BoardHardware:
    def __init__(self, capture, pins):
        import adccap

        if capture["ts_us"] != adccap.PERIOD_US:
            raise ValueError("capture.ts_us must be %d us on this board" % adccap.PERIOD_US)
        self.t0_us = int(capture["t0_us"])
        self._adccap = adccap
        self.radio, adc = _radio_and_adc(pins)
        adccap.init(adc)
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
