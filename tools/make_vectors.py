#!/usr/bin/env python3
"""Write tests/vectors/radio_trigger.json from usloc.radio (spec: docs/protocol.md).

The C beacon firmware's host tests decode every vector; tests/test_radio.py checks the Python
side against the spec's CRC check value and a packet worked out by hand, so the vectors carry
two independent implementations against each other."""
import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "shared"))
from usloc import radio  # noqa: E402

OUT = os.path.join(os.path.dirname(__file__), "..", "tests", "vectors", "radio_trigger.json")


def main():
    valid = []
    for net, beacon, seq, arg in [(0, 1, 0, 20), (0, 2, 1, 20), (0, 3, 2, 20),
                                  (7, 1, 0x1234, 20), (255, 254, 0xFFFF, 64),
                                  (42, 17, 0x8000, 1), (1, 200, 0x00FF, 10)]:
        pkt = radio.encode(net, beacon, seq, radio.CMD_EMIT, arg)
        valid.append({"hex": pkt.hex(), "network": net, "beacon": beacon, "sequence": seq,
                      "command": radio.CMD_EMIT, "arg": arg})
    good = bytearray(radio.encode(0, 1, 5))
    invalid = []
    flipped = bytearray(good)
    flipped[2] ^= 0x01  # payload bit flipped after the CRC was computed
    invalid.append({"hex": flipped.hex(), "why": "crc"})
    bad_crc = bytearray(good)
    bad_crc[7] ^= 0x80
    invalid.append({"hex": bad_crc.hex(), "why": "crc"})
    invalid.append({"hex": good[:7].hex(), "why": "length"})
    invalid.append({"hex": (good + b"\x00").hex(), "why": "length"})
    for why, fields in [("command", (0, 1, 5, 0x02, 20)),
                        ("arg", (0, 1, 5, radio.CMD_EMIT, 0)),
                        ("arg", (0, 1, 5, radio.CMD_EMIT, 65)),
                        ("beacon", (0, 0, 5, radio.CMD_EMIT, 20)),
                        ("beacon", (0, 255, 5, radio.CMD_EMIT, 20))]:
        invalid.append({"hex": bytes(radio.encode_into(bytearray(8), *fields)).hex(), "why": why})
    with open(OUT, "w") as f:
        json.dump({"spec": "docs/protocol.md", "valid": valid, "invalid": invalid}, f, indent=1)
        f.write("\n")
    print("wrote %d valid, %d invalid vectors to %s"
          % (len(valid), len(invalid), os.path.normpath(OUT)))


if __name__ == "__main__":
    main()
