"""dtras_link.py — a small Python codec of link protocol v2 (docs/link-protocol.md) for the
firmware's tools and smoke test. Independent of the C and Rust codecs (it is the oracle that
writes tests/data/link_frames.txt). Must not import anything outside the standard library."""
import struct

def crc16(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc

def cobs(data):
    out, block = bytearray(), bytearray()
    for b in data:
        if b == 0:
            out += bytes([len(block) + 1]) + block
            block = bytearray()
        else:
            block.append(b)
            if len(block) == 254:
                out += bytes([255]) + block
                block = bytearray()
    out += bytes([len(block) + 1]) + block
    return bytes(out)

def uncobs(data):
    out, i = bytearray(), 0
    while i < len(data):
        code = data[i]
        if code == 0 or i + code > len(data) or 0 in data[i + 1:i + code]:
            return None
        out += data[i + 1:i + code]
        i += code
        if code < 0xFF and i < len(data):
            out.append(0)
    return bytes(out)

LAYOUT = {  # name: (type, payload struct format)
    "Hello": (0x01, "<B"),
    "SetDuties": (0x02, "<4H"),
    "Arm": (0x03, "<H"),
    "Disarm": (0x04, "<"),
    "Heartbeat": (0x05, "<H"),
    "HelloAck": (0x81, "<BHH"),
    "Telemetry": (0x82, "<Iii3h3h3h4HBBB"),
    "Status": (0x83, "<BBB"),
}
BY_TYPE = {t: (name, fmt) for name, (t, fmt) in LAYOUT.items()}
ARM_MAGIC = 0xA55A

def body_of(t, seq, payload):
    b = bytes([t, seq]) + payload
    return b + struct.pack("<H", crc16(b))

def frame_of(body):
    return cobs(body) + b"\x00"

def encode(name, seq, *fields):
    t, fmt = LAYOUT[name]
    return frame_of(body_of(t, seq, struct.pack(fmt, *fields)))

def decode_body(body):
    """(name, seq, fields) or None (bad CRC, unknown type, wrong length)."""
    if body is None or len(body) < 4:
        return None
    if crc16(body[:-2]) != struct.unpack("<H", body[-2:])[0]:
        return None
    if body[0] not in BY_TYPE:
        return None
    name, fmt = BY_TYPE[body[0]]
    if len(body) - 4 != struct.calcsize(fmt):
        return None
    return name, body[1], struct.unpack(fmt, body[2:-2])

class Decoder:
    def __init__(self):
        self.buf = bytearray()
    def feed(self, data):
        out = []
        for b in data:
            if b:
                self.buf.append(b)
                continue
            if self.buf:
                m = decode_body(uncobs(bytes(self.buf))) if len(self.buf) <= 66 else None
                if m:
                    out.append(m)
            self.buf = bytearray()
        return out
