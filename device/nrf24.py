"""nRF24L01 as a fixed-latency trigger transmitter (docs/protocol.md "Radio trigger packet").

Configured once and left powered up as a transmitter with auto-acknowledge and retransmits off,
so a trigger is: payload over SPI, a CE pulse, 130 us PLL settling, 137 us on air, every time.
The scratch buffers are made here once; load() allocates nothing."""
import time

from machine import Pin
from micropython import const

# registers (nRF24L01+ product specification, section 9)
_CONFIG = const(0x00)
_EN_AA = const(0x01)  # auto-acknowledge per pipe: 0, none
_EN_RXADDR = const(0x02)
_SETUP_AW = const(0x03)
_SETUP_RETR = const(0x04)  # ARD (retransmit delay) << 4 | ARC (count): 0, no retransmits
_RF_CH = const(0x05)
_RF_SETUP = const(0x06)
_STATUS = const(0x07)
_RX_ADDR_P0 = const(0x0A)
_TX_ADDR = const(0x10)
_RX_PW_P0 = const(0x11)
_DYNPD = const(0x1C)  # dynamic payload length per pipe: 0, fixed lengths
_FEATURE = const(0x1D)  # EN_DPL, EN_ACK_PAY, EN_DYN_ACK: 0, none

# CONFIG bits
_EN_CRC = const(0x08)  # hardware CRC on
_CRCO = const(0x04)  # CRC of 2 bytes (0: 1 byte)
_PWR_UP = const(0x02)  # powered up (0: power down)
_PRIM_RX = const(0x01)  # receiver (0: transmitter)

# EN_RXADDR bits
_ERX_P0 = const(0x01)  # pipe 0 enabled

# SETUP_AW values
_AW_5_BYTES = const(0x03)

# RF_SETUP bits
_RF_DR_LOW = const(0x20)  # with RF_DR_HIGH 0: 250 kbps
_RF_DR_HIGH = const(0x08)  # 2 Mbps; both 0: 1 Mbps
_RF_PWR_0DBM = const(0x06)  # RF_PWR bits 2..1: 11 = 0 dBm (00 = -18 dBm)

# STATUS bits (write 1 to clear)
_TX_DS = const(0x20)  # the packet sent
_MAX_RT = const(0x10)  # retransmits exhausted

# instructions
_W_REGISTER = const(0x20)  # | register address
_W_TX_PAYLOAD = const(0xA0)
_FLUSH_TX = const(0xE1)

# the values written: a transmitter (PRIM_RX 0) with a 2-byte CRC, at 1 Mbps and 0 dBm
_CONFIG_TX = const(_EN_CRC | _CRCO)
_RF_1MBPS_0DBM = const(_RF_PWR_0DBM)  # RF_DR_LOW = RF_DR_HIGH = 0


class Trigger:
    def __init__(self, spi, cs, ce, channel, address, payload_bytes=8):
        self.spi = spi
        self.cs = cs
        self.ce = ce
        cs.init(Pin.OUT, value=1)
        ce.init(Pin.OUT, value=0)
        self._tx = bytearray(1 + payload_bytes)
        self._tx[0] = _W_TX_PAYLOAD
        self._cmd = bytearray(2)
        self._cmd1 = memoryview(self._cmd)[:1]
        self._rx = bytearray(2)
        time.sleep_ms(5)  # power-on reset time
        self._write(_CONFIG, _CONFIG_TX)  # powered down while configuring
        self._write(_EN_AA, 0)
        self._write(_SETUP_RETR, 0)
        self._write(_EN_RXADDR, _ERX_P0)
        self._write(_SETUP_AW, _AW_5_BYTES)
        self._write(_RF_CH, channel)
        self._write(_RF_SETUP, _RF_1MBPS_0DBM)
        self._write(_DYNPD, 0)
        self._write(_FEATURE, 0)
        self._write(_RX_PW_P0, payload_bytes)
        self._write_bytes(_TX_ADDR, address)
        self._write_bytes(_RX_ADDR_P0, address)
        self._command(_FLUSH_TX)
        self._write(_STATUS, _TX_DS | _MAX_RT)
        self._write(_CONFIG, _CONFIG_TX | _PWR_UP)  # stays powered up from now on
        time.sleep_ms(2)  # the one 1.5 ms power-up
        if self._read(_RF_CH) != channel:
            raise OSError("nRF24L01 does not answer on SPI")

    def _command(self, cmd):
        self._cmd[0] = cmd
        self.cs(0)
        self.spi.write(self._cmd1)
        self.cs(1)

    def _write(self, reg, value):
        self._cmd[0] = _W_REGISTER | reg
        self._cmd[1] = value
        self.cs(0)
        self.spi.write(self._cmd)
        self.cs(1)

    def _write_bytes(self, reg, data):
        self._cmd[0] = _W_REGISTER | reg
        self.cs(0)
        self.spi.write(self._cmd1)
        self.spi.write(data)
        self.cs(1)

    def _read(self, reg):
        self._cmd[0] = reg
        self._cmd[1] = 0xFF
        self.cs(0)
        self.spi.write_readinto(self._cmd, self._rx)
        self.cs(1)
        return self._rx[1]

    def load(self, pkt):
        """Put pkt in the TX FIFO. Raising CE (self.ce) then sends it: the caller raises it in
        the same instant as it starts the capture timer (adccap.start(..., mark=ce))."""
        self._command(_FLUSH_TX)  # a packet left by a failed send must not go out with this CE
        tx = self._tx
        for i in range(len(pkt)):
            tx[i + 1] = pkt[i]
        self.cs(0)
        self.spi.write(tx)
        self.cs(1)

    def end_pulse(self):
        time.sleep_us(15)  # CE high >= 10 us starts one transmission
        self.ce(0)

    def sent(self):
        """True once the packet is on air (TX_DS), clearing the flag for the next one."""
        if self._read(_STATUS) & _TX_DS:
            self._write(_STATUS, _TX_DS)
            return True
        return False
