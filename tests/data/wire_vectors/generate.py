#!/usr/bin/env python3
"""Test vectors of the device link's wire format, version 2 (src/transport/wire.rs),
made by an implementation independent of exobench's: Python's struct and hmac.

A device's firmware can be tested against them: decode every datagram of
input/datagrams.json with its key and compare with expected/verdicts.json;
feed each sequence of expected/sequences.json to the sequence window.

    python3 tests/data/wire_vectors/generate.py
"""
import hashlib
import hmac
import json
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
KEY = bytes(range(32))
OTHER_KEY = bytes(range(100, 132))
SPAN = 1 << 16


def message(key, kind, sender, peer, seq, body, version=2, magic=b"EXOB"):
    payload = struct.pack("<QQQ", sender, peer, seq) + body
    head = magic + bytes([version, kind]) + struct.pack("<H", len(payload))
    tag = hmac.new(key, head + payload, hashlib.sha256).digest()
    return head + payload + tag


def sensor_body(f):
    b = struct.pack("<d", f["time"])
    for name in ["q", "qd", "fsr"]:
        b += struct.pack("<%dd" % len(f[name]), *f[name])
    for w in f["wrench"]:
        b += struct.pack("<6d", *w)
    b += struct.pack("<4d", *f["torque"])
    b += struct.pack("<I", f["status"])
    r = f["report"]
    b += struct.pack("<5I", r["auth_failed"], r["replayed"], r["clamped"], r["refused"], r["watchdog"])
    return b


def command_body(c):
    return struct.pack("<d4dB3xI", c["time"], *c["torque"], c["mode"], c["heartbeat"])


def control_body(op):
    return bytes([op]) + bytes(7)


def weights_body(update, sizes, weights):
    return (struct.pack("<QB", update, len(sizes)) + struct.pack("<%dH" % len(sizes), *sizes)
            + struct.pack("<%dd" % len(weights), *weights))


def main():
    frame = {
        "time": 12.345,
        "q": [0.1, 0.2, -0.05, 0.3, 0.4, 0.0],
        "qd": [1.0, -1.0, 0.5, -0.5, 0.25, -0.25],
        "fsr": [10.0, 20.0, 30.0, 40.0, 0.0, 0.0, 5.5, 6.5],
        "wrench": [[float(i * 6 + j) for j in range(6)] for i in range(4)],
        "torque": [1.5, -2.0, 0.0, 3.25],
        "status": 4,
        "report": {"auth_failed": 3, "replayed": 2, "clamped": 1, "refused": 0, "watchdog": 0},
    }
    command = {"time": 1.25, "torque": [1.5, -2.0, 0.0, 3.25], "mode": 1, "heartbeat": 7}
    sizes = [6, 2, 1]
    weights = [0.5 * i - 4.0 for i in range(17)]
    host, device = 0x1111222233334444, 0x5555666677778888

    cases = []
    expected = []

    def add(name, key, datagram, verdict, **fields):
        cases.append({"name": name, "key": key.hex(), "datagram": datagram.hex()})
        expected.append(dict({"name": name, "verdict": verdict}, **fields))

    s = {"sender": device, "peer": host, "seq": 42}
    add("sensor_frame", KEY, message(KEY, 1, device, host, 42, sensor_body(frame)), "ok",
        kind="sensor", session=s, frame=frame)
    s = {"sender": host, "peer": device, "seq": 43}
    add("command", KEY, message(KEY, 2, host, device, 43, command_body(command)), "ok",
        kind="command", session=s, command=command)
    add("hello", KEY, message(KEY, 4, host, 0, 1, control_body(1)), "ok",
        kind="control", session={"sender": host, "peer": 0, "seq": 1}, op="hello")
    for op, name in [(2, "arm"), (3, "disarm"), (4, "emergency_stop")]:
        add(name, KEY, message(KEY, 4, host, device, 44 + op, control_body(op)), "ok",
            kind="control", session={"sender": host, "peer": device, "seq": 44 + op}, op=name)
    add("weights", KEY, message(KEY, 3, host, device, 50, weights_body(9, sizes, weights)), "ok",
        kind="weights", session={"sender": host, "peer": device, "seq": 50},
        update=9, sizes=sizes, weights=weights)

    good = bytearray(message(KEY, 2, host, device, 43, command_body(command)))
    flipped = bytearray(good)
    flipped[40] ^= 0x01
    add("command_one_bit_flipped", KEY, bytes(flipped), "auth")
    add("command_under_another_key", KEY, message(OTHER_KEY, 2, host, device, 43,
        command_body(command)), "auth")
    add("command_truncated", KEY, bytes(good[:-1]), "size")
    add("command_with_a_byte_more", KEY, bytes(good) + b"\x00", "size")
    add("version_1", KEY, message(KEY, 2, host, device, 43, command_body(command), version=1),
        "version")
    add("bad_magic", KEY, message(KEY, 2, host, device, 43, command_body(command), magic=b"EXOC"),
        "magic")
    bad_mode = dict(command, mode=9)
    add("command_mode_9", KEY, message(KEY, 2, host, device, 43, command_body(bad_mode)), "kind")
    add("control_op_0", KEY, message(KEY, 4, host, device, 60, control_body(0)), "kind")
    nan = struct.pack("<d", float("nan"))
    nan_cmd = struct.pack("<d", 1.25) + nan + struct.pack("<3dB3xI", 0.0, 0.0, 0.0, 1, 8)
    add("command_nan_torque_is_authentic", KEY, message(KEY, 2, host, device, 61, nan_cmd), "ok",
        kind="command", session={"sender": host, "peer": device, "seq": 61},
        command={"time": 1.25, "torque": ["NaN", 0.0, 0.0, 0.0], "mode": 1, "heartbeat": 8})
    add("empty", KEY, b"", "size")

    # The sequence window: each number with its verdict, from a fresh window.
    seqs = [1, 2, 2, 1, 5, 4, 5 + SPAN, 5 + SPAN - 1, 2 ** 64 - 1, 5 + SPAN]
    window_last, verdicts = 0, []
    for q in seqs:
        if q <= window_last:
            verdicts.append({"seq": q, "verdict": "replay"})
        elif q - window_last - 1 >= SPAN:
            verdicts.append({"seq": q, "verdict": "out_of_window"})
        else:
            verdicts.append({"seq": q, "verdict": "new", "gap": q - window_last - 1})
            window_last = q

    def dump(path, value):
        with open(os.path.join(HERE, path), "w") as f:
            json.dump(value, f, indent=1)
            f.write("\n")

    dump("input/datagrams.json", cases)
    dump("expected/verdicts.json", expected)
    dump("expected/sequences.json", {"span": SPAN, "sequence": verdicts})


if __name__ == "__main__":
    main()
