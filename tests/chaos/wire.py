"""An independent Python implementation of swimcap's wire formats, for hostile peers.

Written from docs/protocol.md (not from the C++ code) so that a datagram this module
builds with the right key being *accepted* by a node proves both sides agree on the
format, and the rejections of the forged variants then mean what they say.

  signed datagram   "SWC1" | version u8 | key id u32 BE | length u16 BE | SignedPayload |
                    HMAC-SHA256(key, everything before)
  TCP frame         length u32 BE | serialized Envelope (node channel) or JSON (control)
"""
import hashlib
import hmac
import json
import struct

MAGIC = b"SWC1"
VERSION = 1
TRIGGER_START, TRIGGER_STOP = 1, 2
TAKE_ARM, TAKE_START, TAKE_STOP, TAKE_ABORT = 1, 2, 3, 4


def varint(n):
    if n < 0:
        n += 1 << 64
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def field_varint(num, value):
    return varint(num << 3) + varint(value)


def field_bytes(num, data):
    if isinstance(data, str):
        data = data.encode()
    return varint((num << 3) | 2) + varint(len(data)) + data


def trigger(action, take_id, session_time_ns, sequence):
    return (field_varint(1, action) + field_bytes(2, take_id) + field_varint(3, session_time_ns)
            + field_varint(4, sequence))


def signed_payload(sender_id, sequence, send_time_ns, trigger_bytes):
    p = field_bytes(1, sender_id) + field_varint(2, sequence)
    if send_time_ns is not None:
        p += field_varint(3, send_time_ns)
    return p + field_bytes(10, trigger_bytes)


def seal(key_id, key, payload):
    head = MAGIC + bytes([VERSION]) + struct.pack(">IH", key_id, len(payload)) + payload
    return head + hmac.new(key, head, hashlib.sha256).digest()


def parse_key(text):
    if text.startswith("hex:"):
        return bytes.fromhex(text[4:])
    return bytes.fromhex(text)


def _read_varint(b, i):
    shift = n = 0
    while True:
        c = b[i]
        i += 1
        n |= (c & 0x7F) << shift
        shift += 7
        if not c & 0x80:
            return n, i


def decode_fields(b):
    """{field number: [values]} of one protobuf message (varint and length fields only)."""
    out, i = {}, 0
    while i < len(b):
        key, i = _read_varint(b, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = _read_varint(b, i)
            if v >= 1 << 63:
                v -= 1 << 64
        elif wt == 2:
            ln, i = _read_varint(b, i)
            v = b[i:i + ln]
            i += ln
        else:
            raise ValueError("wire type %d" % wt)
        out.setdefault(num, []).append(v)
    return out


def open_datagram(d):
    """(key_id, sender, sequence, send_time, action, take_id, session_time) of a datagram, unverified."""
    if len(d) < 43 or d[:4] != MAGIC:
        return None
    key_id, ln = struct.unpack(">IH", d[5:11])
    p = decode_fields(d[11:11 + ln])
    if 10 not in p:
        return None
    t = decode_fields(p[10][0])
    return {"key_id": key_id, "sender": p.get(1, [b""])[0].decode(errors="replace"), "sequence": p.get(2, [0])[0],
            "send_time_ns": p.get(3, [None])[0], "action": t.get(1, [0])[0],
            "take_id": t.get(2, [b""])[0].decode(errors="replace"), "session_time_ns": t.get(3, [None])[0]}


def frame(body):
    return struct.pack(">I", len(body)) + body


def control_frame(obj):
    return frame(json.dumps(obj).encode())


def envelope_take_command(command_id, action, take_id, take_name="evil", output_dir="evil", session_time_ns=None):
    tc = field_varint(1, command_id) + field_varint(2, action) + field_bytes(3, take_id)
    if take_name:
        tc += field_bytes(4, take_name)
    if output_dir:
        tc += field_bytes(5, output_dir)
    if session_time_ns is not None:
        tc += field_varint(6, session_time_ns)
    return field_bytes(5, tc)  # Envelope.take_command = 5


def envelope_hello(node_id, hostname="spy", protocol_version=1):
    # Hello: protocol_version 1, node_id 2, hostname 3, software_version 4.
    return field_bytes(1, field_varint(1, protocol_version) + field_bytes(2, node_id) + field_bytes(3, hostname)
                       + field_bytes(4, "0.1.0"))


def envelope_kind(body):
    """What a node-channel Envelope from the server is: hello_challenge (12), hello_reply_accepted /
    hello_reply_refused (2, HelloReply.accepted = 1), error (3), take_command (5), or other."""
    try:
        f = decode_fields(body)
    except (ValueError, IndexError):
        return "undecodable"
    if 12 in f:
        return "hello_challenge"
    if 2 in f:
        return "hello_reply_accepted" if decode_fields(f[2][0]).get(1, [0])[0] else "hello_reply_refused"
    return {3: "error", 5: "take_command"}.get(next(iter(f), 0), "other")
