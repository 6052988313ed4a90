#!/usr/bin/env python3
"""Hostile inputs that once made exobench's readers run without end, grow
without bound or answer wrongly, written byte by byte here (MCAP records,
CDR messages, C3D blocks) independently of exobench's writers.

Each case is tests/data/hostile/<case>/{input,expected}: the input files (a
recording or table and the lab testbed that maps it) and expected/result.txt,
the outcome tests/suite/hostile.rs checks, with the work and memory it may
take per input byte:

    error: <text the error must contain>
    events_error: <text the error of reading EVENT:TIMES alone must contain>
    runs: <the runs written, comma-separated>
    rows: <rows of the first run's jointAngles file>
    salvage_cut: <text the cut must contain when read with --salvage>

    python3 tests/data/hostile/generate.py
"""
import os
import shutil
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
NAME = "subject_01_cond_01_run_01_session.mcap"


# --- MCAP (unchunked, no summary: the sequential reader) -------------------

def s(text):
    b = text.encode()
    return struct.pack("<I", len(b)) + b


def record(op, body):
    return bytes([op]) + struct.pack("<Q", len(body)) + body


def mcap(schema_name, schema_text, messages, topic="/lab/state"):
    """messages: (log_time_ns, cdr_bytes)."""
    out = b"\x89MCAP0\r\n"
    out += record(0x01, s("ros2") + s("hostile/generate.py"))
    out += record(0x03, struct.pack("<H", 1) + s(schema_name) + s("ros2msg") + s(schema_text))
    out += record(0x04, struct.pack("<HH", 1, 1) + s(topic) + s("cdr") + struct.pack("<I", 0))
    for seq, (t, data) in enumerate(messages):
        out += record(0x05, struct.pack("<HIQQ", 1, seq, t, t) + data)
    out += record(0x0F, struct.pack("<I", 0))
    out += record(0x02, struct.pack("<QQI", 0, 0, 0))
    return out + b"\x89MCAP0\r\n"


def cdr(*fields):
    """Little-endian plain CDR: fields as (struct format, value), aligned
    from the end of the 4-byte encapsulation header."""
    b = bytearray(b"\x00\x01\x00\x00")
    for fmt, v in fields:
        size = struct.calcsize("<" + fmt[-1])
        while (len(b) - 4) % size:
            b.append(0)
        b += struct.pack("<" + fmt, *(v if isinstance(v, tuple) else (v,)))
    return bytes(b)


def testbed(name, ingest):
    return f"name: {name}\ndescription: hostile input ({name})\ningest:\n{ingest}"


JOINTS = ["l_hip_y", "l_knee_y", "l_ankle_y", "r_hip_y", "r_knee_y", "r_ankle_y"]


def q_map(topic="/lab/state", field="q"):
    lines = "".join(f'        "{field}[{i}]": jointAngles.{j}\n' for i, j in enumerate(JOINTS))
    return f"  mcap:\n    - topic: {topic}\n      unit: deg\n      channels:\n{lines}"


def case(name, files, result):
    d = os.path.join(HERE, name)
    shutil.rmtree(d, ignore_errors=True)
    os.makedirs(os.path.join(d, "input"))
    os.makedirs(os.path.join(d, "expected"))
    for f, data in files.items():
        mode = "wb" if isinstance(data, bytes) else "w"
        with open(os.path.join(d, "input", f), mode) as fh:
            fh.write(data)
    with open(os.path.join(d, "expected", "result.txt"), "w") as fh:
        fh.write(result)


def q_message(t, v):
    return (t, cdr(("6d", tuple(v + k for k in range(6)))))


Q_SCHEMA = "float64[6] q\n"


def branching(levels):
    """Types that branch in two, `levels` deep: 2^levels leaves from a few
    hundred bytes of schema."""
    text = "float64[6] q\nlab/T1 a\nlab/T1 b\n"
    for i in range(1, levels):
        text += f"{'=' * 40}\nMSG: lab/T{i}\nlab/T{i + 1} a\nlab/T{i + 1} b\n"
    text += f"{'=' * 40}\nMSG: lab/T{levels}\nfloat64 x\n"
    return text


def schema_cases():
    msgs = [q_message(i * 10_000_000, 0.1 * i) for i in range(300)]
    for levels, result in [
        (24, "error: the message bytes do not match its schema\n"),
        (40, "error: types nest deeper than the budget of 32\n"),
    ]:
        case(
            f"schema_branching_{levels}",
            {
                NAME: mcap("lab/msg/Branch", branching(levels), msgs),
                "testbed.yaml": testbed("branching", "  rate_hz: 100\n" + q_map()),
            },
            result,
        )
    # An array of a type without fields: each element is the one byte ROS 2
    # writes for it, so the count is bounded by the message's bytes.
    text = f"float64[6] q\nlab/Empty[1000000000000] e\n{'=' * 40}\nMSG: lab/Empty\n"
    case(
        "empty_type_array",
        {
            NAME: mcap("lab/msg/WithEmpty", text, msgs),
            "testbed.yaml": testbed("empty", "  rate_hz: 100\n" + q_map()),
        },
        "error: lab/state.e\n",
    )


def timestamp_cases():
    msgs = [q_message(i * 10_000_000, 0.1 * i) for i in range(300)]
    msgs.append(q_message(10**18, 1.0))
    case(
        "far_off_timestamp",
        {
            NAME: mcap("lab/msg/Q", Q_SCHEMA, msgs),
            "testbed.yaml": testbed("far_off", "  rate_hz: 100\n" + q_map()),
        },
        "runs: subject_01_cond_01_run_01\n",
    )
    sparse = [q_message(i * 9_000_000_000, 0.1 * i) for i in range(51)]
    case(
        "output_amplification",
        {
            NAME: mcap("lab/msg/Q", Q_SCHEMA, sparse),
            "testbed.yaml": testbed(
                "amplification", "  rate_hz: 10000\n  max_gap_s: 10\n" + q_map()
            ),
        },
        "error: over the budget of 16 output cells per input sample\n",
    )
    # A uint64 header stamp that does not fit in nanoseconds.
    text = (
        f"std_msgs/Header header\nfloat64[6] q\n{'=' * 40}\nMSG: std_msgs/Header\n"
        f"builtin_interfaces/Time stamp\nstring frame_id\n{'=' * 40}\n"
        "MSG: builtin_interfaces/Time\nuint64 sec\nuint32 nanosec\n"
    )

    def stamped(i, sec):
        return (
            i * 10_000_000,
            cdr(("Q", sec), ("I", 0), ("I", 1), ("B", 0), ("6d", tuple(float(k) for k in range(6)))),
        )

    case(
        "stamp_overflow",
        {
            NAME: mcap("lab/msg/Stamped", text, [stamped(i, 2**63 + i) for i in range(10)]),
            "testbed.yaml": testbed("stamp", "  rate_hz: 100\n  time: header\n" + q_map()),
        },
        "error: header.stamp.sec\n",
    )


def table_cases():
    # 10^5 columns, the last named as the first: the duplicate check must be
    # linear (it was quadratic: 59 s here, no end at 10^6).
    digits = "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"

    def name(i):
        out = ""
        while True:
            out = digits[i % 62] + out
            i //= 62
            if i == 0:
                return out

    cols = ["time"] + [name(i) for i in range(100_000)] + [name(0)]
    header = ",".join(cols)
    # One short row: the header alone is the hostile part.
    rows = "0,1\n"
    tables = "  rate_hz: 100\n  tables:\n    - file: \"*_wide.csv\"\n      unit: deg\n      columns:\n"
    tables += "".join(f'        "{name(i)}": jointAngles.{j}\n' for i, j in enumerate(JOINTS))
    # Past the column limit: refused by its count, before any per-column work.
    case(
        "wide_csv",
        {"subject_01_cond_01_run_01_wide.csv": header + "\n" + rows, "testbed.yaml": testbed("wide", tables)},
        "error: columns: over the limit of 4096 for a table\n",
    )
    # Within the limit, a name twice: found in one pass over the header.
    cols = ["time"] + [name(i) for i in range(4000)] + [name(0)]
    case(
        "duplicate_column_csv",
        {"subject_01_cond_01_run_01_wide.csv": ",".join(cols) + "\n" + rows, "testbed.yaml": testbed("wide", tables)},
        "error: column name appears twice in the header\n",
    )


# --- C3D (Intel, float points, no analog) ----------------------------------

MARKERS = ["LHipAngles", "LKneeAngles", "LAnkleAngles", "RHipAngles", "RKneeAngles", "RAnkleAngles"]


def c3d(frames, markers=MARKERS, event_dims=None, header_frames=None, trial_end=None):
    """A C3D file: header block, parameter blocks, float point data; and
    where its data starts. `header_frames`: what the header's last frame
    promises (default `frames`); `trial_end`: TRIAL:ACTUAL_END_FIELD, as a
    long file gives its count."""

    def group(gid, gname):
        n = gname.encode()
        return bytes([len(n), (-gid) & 0xFF]) + n + struct.pack("<h", 3) + bytes([0])

    def param(gid, pname, ptype, dims, data):
        n = pname.encode()
        body = bytes([ptype & 0xFF, len(dims)]) + bytes(dims) + data + bytes([0])
        return bytes([len(n), gid]) + n + struct.pack("<h", 2 + len(body)) + body

    def strings(items, width):
        return b"".join(i.ljust(width).encode() for i in items)

    rate, first = 100.0, 1
    width = max(len(m) for m in markers)
    recs = [
        group(1, "POINT"),
        param(1, "USED", 2, [], struct.pack("<h", len(markers))),
        param(1, "FRAMES", 2, [], struct.pack("<h", frames)),
        param(1, "SCALE", 4, [], struct.pack("<f", -1.0)),
        param(1, "RATE", 4, [], struct.pack("<f", rate)),
        param(1, "LABELS", -1, [width, len(markers)], strings(markers, width)),
        param(1, "DESCRIPTIONS", -1, [1, len(markers)], b" " * len(markers)),
        param(1, "UNITS", -1, [3], b"deg"),
        group(2, "ANALOG"),
        param(2, "USED", 2, [], struct.pack("<h", 0)),
        param(2, "RATE", 4, [], struct.pack("<f", rate)),
        group(3, "EVENT"),
        param(3, "USED", 2, [], struct.pack("<h", 2)),
        param(3, "LABELS", -1, [11, 2], strings(["Foot Strike", "Foot Strike"], 11)),
        param(3, "CONTEXTS", -1, [5, 2], strings(["Left", "Right"], 5)),
    ]
    if trial_end is not None:
        recs.append(group(4, "TRIAL"))
        recs.append(param(4, "ACTUAL_START_FIELD", 2, [2], struct.pack("<HH", 1, 0)))
        recs.append(param(4, "ACTUAL_END_FIELD", 2, [2], struct.pack("<HH", trial_end & 0xFFFF, trial_end >> 16)))
    if event_dims is None:
        recs.append(param(3, "TIMES", 4, [2, 2], struct.pack("<4f", 0, 0.1, 0, 0.3)))
    else:
        # Dimensions whose product does not fit in 64 bits.
        recs.append(param(3, "TIMES", 4, event_dims, struct.pack("<4f", 0, 0.1, 0, 0.3)))
    last = bytearray(recs[-1])
    # The last record's offset is 0: the parameters end there.
    n = last[0]
    last[2 + n:4 + n] = struct.pack("<h", 0)
    recs[-1] = bytes(last)
    params = b"".join(recs)
    blocks = (4 + len(params) + 511) // 512
    section = bytes([1, 0x50, blocks, 84]) + params
    section += b"\x00" * (blocks * 512 - len(section))
    data_block = 2 + blocks
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    promised = frames if header_frames is None else header_frames
    struct.pack_into("<HHHHH", header, 2, len(markers), 0, first, first + promised - 1, 0)
    struct.pack_into("<f", header, 12, -1.0)
    struct.pack_into("<HH", header, 16, data_block, 0)
    struct.pack_into("<f", header, 20, rate)
    data = b""
    for f in range(frames):
        for m in range(len(markers)):
            data += struct.pack("<4f", 10.0 * m + 0.1 * f, 0.0, 0.0, 0.0)
    return bytes(header) + section + data, len(header) + len(section)


def c3d_cases():
    points = "  rate_hz: 100\n  c3d:\n    unit: deg\n    events: true\n    points:\n"
    points += "".join(f'      "{m}[0]": jointAngles.{j}\n' for m, j in zip(MARKERS, JOINTS))
    whole, start = c3d(300)
    # Cut at 43 %: inside the data; the whole frames before the cut remain.
    cut = whole[: len(whole) * 43 // 100]
    present = (len(cut) - start) // (16 * len(MARKERS))
    case(
        "c3d_cut",
        {"subject_01_cond_01_run_01.c3d": cut, "testbed.yaml": testbed("c3d_cut", points)},
        f"error: the header promises 300 frames, the file holds {present}\n"
        f"salvage_cut: the header promises 300 frames, the file holds {present}; {present} kept\n",
    )
    case(
        "c3d_event_count",
        {
            "subject_01_cond_01_run_01.c3d": c3d(300, event_dims=[255] * 9)[0],
            "testbed.yaml": testbed("c3d_events", points),
        },
        # It once wrapped; c3dio's own product of them overflows too.
        "error: EVENT:TIMES`: the dimensions' product overflows\n"
        "events_error: the dimensions' product overflows\n",
    )


def long_c3d_cases():
    points = "  rate_hz: 100\n  c3d:\n    unit: deg\n    points:\n"
    points += "".join(f'      "{m}[0]": jointAngles.{j}\n' for m, j in zip(MARKERS, JOINTS))
    # A long file's header cannot count its frames (16 bits): the TRIAL
    # fields do, and they are what a short file is checked against.
    case(
        "c3d_long_frames",
        {
            "subject_01_cond_01_run_01.c3d": c3d(300, header_frames=100, trial_end=300)[0],
            "testbed.yaml": testbed("c3d_long", points),
        },
        "runs: subject_01_cond_01_run_01\nrows: 300\n",
    )
    case(
        "c3d_long_frames_cut",
        {
            "subject_01_cond_01_run_01.c3d": c3d(300, header_frames=100, trial_end=400)[0],
            "testbed.yaml": testbed("c3d_long_cut", points),
        },
        "error: TRIAL:ACTUAL_END_FIELD`: the header promises 400 frames, the file holds 300\n",
    )


def main():
    schema_cases()
    timestamp_cases()
    table_cases()
    c3d_cases()
    long_c3d_cases()


if __name__ == "__main__":
    main()
