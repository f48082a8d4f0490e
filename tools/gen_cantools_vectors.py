#!/usr/bin/env python3
"""Generate bit-exact codec reference vectors with cantools.

Builds a DBC with many layouts (Intel and Motorola, odd start bits and lengths, signed,
scaled with offset, IEEE float32/float64, multiplexed, 64-byte CAN FD, signals ending in the
last byte), then records for each message:

* encode vectors: physical values -> bytes encoded by cantools;
* decode vectors: random bytes -> values decoded by cantools.

Values are stored exactly: ["i", <int>] for Python ints, ["f", <u64 bits of the double>] for
floats (JSON float text would not survive a non-round-tripping parser; NaN is not JSON).

Writes tests/data/cantools_vectors.dbc and tests/data/cantools_vectors.json. Deterministic
(fixed seed). Usage: python3 tools/gen_cantools_vectors.py  (needs `pip install cantools`).
"""

import json
import os
import random
import struct

import cantools

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
OUT_DIR = os.path.join(ROOT, "tests", "data")
rng = random.Random(20261212)

LENGTHS = [1, 3, 7, 12, 13, 31, 33, 63, 64]


def be_end(start, length):
    """Exclusive end of a Motorola signal in big-endian bit numbering."""
    return 8 * (start // 8) + (7 - start % 8) + length


def be_start_for(msb_pos):
    """Sawtooth start bit of the MSB at big-endian position msb_pos."""
    return 8 * (msb_pos // 8) + (7 - msb_pos % 8)


messages = []  # (name, id, size, [signal lines], extra lines)
next_id = [1]


def add(name, size, sigs, extra=()):
    mid = next_id[0]
    next_id[0] += 1
    messages.append((name, mid, size, sigs, list(extra)))
    return mid


def sg(name, start, length, intel, signed, factor="1", offset="0", mux=""):
    return ' SG_ %s %s: %d|%d@%d%s (%s,%s) [0|0] "" Vector__XXX' % (
        name, (mux + " ") if mux else "", start, length, 1 if intel else 0,
        "-" if signed else "+", factor, offset)


# 1. Every length x order x sign, at an odd start, and again ending in the last byte.
for length in LENGTHS:
    for intel in (True, False):
        for signed in (False, True):
            size = 8 if length <= 56 else (16 if length < 64 else 12)
            bits = 8 * size
            tag = "%s%s%d" % ("I" if intel else "M", "S" if signed else "U", length)
            # odd start: Intel LSB at 3 (or 1); Motorola MSB at sawtooth bit 5 (be pos 2)
            if intel:
                a = sg("A", 3, length, True, signed)
                z_start = bits - length  # ends exactly in the last bit of the last byte
                b = sg("Z", z_start, length, True, signed)
            else:
                a = sg("A", 5, length, False, signed)
                # MSB such that LSB is bit 0 of the last byte (be position bits-1)
                b = sg("Z", be_start_for(bits - length), length, False, signed)
            if length * 2 + 8 <= bits:
                add("L_" + tag, size, [a, b])
            else:
                add("L_" + tag + "_a", size, [a])
                add("L_" + tag + "_z", size, [b])

# 2. Scaled signals (linear float, linear integer), both orders, and neighbours.
add("SCALED_I", 8, [
    sg("Disp", 1, 16, True, True, "0.05", "0"),
    sg("Cur", 17, 13, True, True, "0.001", "-2.5"),
    sg("Temp", 30, 12, True, False, "0.1", "-40"),
    sg("IntScale", 42, 10, True, False, "2", "10"),
    sg("Neg", 52, 12, True, True, "-0.25", "3"),
])
add("SCALED_M", 8, [
    sg("Disp", 6, 16, False, True, "0.05", "0"),
    sg("Cur", 22, 13, False, True, "0.001", "-2.5"),
    sg("Temp", 33, 12, False, False, "0.1", "-40"),
    sg("IntScale", 51, 10, False, False, "2", "10"),
])

# 3. IEEE floats.
f1 = add("FLOATS_I", 16, [
    sg("F32", 4, 32, True, True), sg("F64", 64, 64, True, True)])
f2 = add("FLOATS_M", 16, [
    sg("F32", 3, 32, False, True), sg("F64", 71, 64, False, True)])
f3 = add("FLOAT_SCALED", 12, [
    sg("F32s", 0, 32, True, True, "0.5", "1"), sg("F64s", 39, 64, False, True, "0.001", "-7")])
valtypes = [(f1, "F32", 1), (f1, "F64", 2), (f2, "F32", 1), (f2, "F64", 2),
            (f3, "F32s", 1), (f3, "F64s", 2)]

# 4. Simple multiplexing (Intel switch + Motorola switch).
add("MUX_I", 8, [
    sg("Sel", 0, 3, True, False, mux="M"),
    sg("Always", 3, 5, True, True),
    sg("P0a", 8, 16, True, True, "0.1", "0", mux="m0"),
    sg("P0b", 24, 32, True, False, mux="m0"),
    sg("P1a", 8, 12, True, False, mux="m1"),
    sg("P1b", 20, 44, True, True, mux="m1"),
    sg("P5", 13, 7, True, False, "3", "1", mux="m5"),
])
add("MUX_M", 8, [
    sg("Sel", 7, 4, False, False, mux="M"),
    sg("P2", 3, 20, False, True, "0.01", "5", mux="m2"),
    sg("P9", 15, 33, False, False, mux="m9"),
    sg("Tail", 63, 0 + 8, False, True),
])

# 5. CAN FD 64 bytes: signals spread over the frame, Motorola ending in the last byte.
add("FD64", 64, [
    sg("Head", 0, 13, True, True),
    sg("Mid", 101, 33, True, False, "0.05", "-100"),
    sg("MotoMid", 250, 31, False, True),
    sg("IntelTail", 385, 63, True, False),
    sg("MotoTail", be_start_for(512 - 7), 7, False, True),
])

dbc_lines = ['VERSION ""', "", "NS_ :", "", "BS_:", "", "BU_:", ""]
for name, mid, size, sigs, _ in messages:
    dbc_lines.append("BO_ %d %s: %d Vector__XXX" % (mid, name, size))
    dbc_lines.extend(sigs)
    dbc_lines.append("")
dbc_lines.append('BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","J1939PG","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","StandardCAN_FD","ExtendedCAN_FD";')
dbc_lines.append('BA_DEF_DEF_ "VFrameFormat" "StandardCAN";')
for name, mid, size, _, _ in messages:
    if size > 8:
        dbc_lines.append('BA_ "VFrameFormat" BO_ %d 14;' % mid)
dbc_lines.append("")
for mid, sig, t in valtypes:
    dbc_lines.append("SIG_VALTYPE_ %d %s : %d;" % (mid, sig, t))
dbc_lines.append("")
dbc_text = "\n".join(dbc_lines)

db = cantools.database.load_string(dbc_text, "dbc", strict=True)


def enc(v):
    if isinstance(v, bool):
        v = int(v)
    if isinstance(v, int):
        return ["i", v]
    return ["f", struct.unpack("<Q", struct.pack("<d", v))[0]]


def raw_range(s):
    if s.is_signed:
        return -(1 << (s.length - 1)), (1 << (s.length - 1)) - 1
    return 0, (1 << s.length) - 1


def pick_raw(s):
    lo, hi = raw_range(s)
    r = rng.random()
    if r < 0.1:
        return lo
    if r < 0.2:
        return hi
    if r < 0.3:
        return rng.choice([v for v in (0, 1, -1, lo + 1, hi - 1) if lo <= v <= hi])
    return rng.randint(lo, hi)


def pick_value(s):
    if s.is_float:
        r = rng.random()
        if r < 0.15:
            v = rng.choice([0.0, -0.0, 1.0, -1.5, 1e-30, 3.4e38, -2.5e-45, 1e300])
            if s.length == 32 and abs(v) > 3.4e38:
                v = 1e30
        elif s.length == 32:
            v = struct.unpack("<f", struct.pack("<f", rng.uniform(-1e6, 1e6)))[0]
            v = v if rng.random() < 0.5 else rng.uniform(-1e6, 1e6)  # needs rounding
        else:
            v = rng.uniform(-1e12, 1e12) * rng.choice([1.0, 1e-20, 1e20])
        return v * s.scale + s.offset if rng.random() < 0.5 else v
    raw = pick_raw(s)
    if s.scale == 1 and s.offset == 0 and isinstance(s.scale, int):
        return raw
    if isinstance(s.scale, int) and isinstance(s.offset, int):
        return raw * s.scale + s.offset  # LinearIntegerConversion: exact ints
    lo, hi = raw_range(s)
    r = rng.random()
    if r < 0.4 or raw in (lo, hi):
        return raw * s.scale + s.offset
    if r < 0.7:
        return (raw + rng.uniform(-0.49, 0.49)) * s.scale + s.offset
    return (raw + 0.5) * s.scale + s.offset if raw < hi else raw * s.scale + s.offset


def signal_mask(s, size):
    """Byte masks of the bits a signal occupies (Intel LSB start / Motorola MSB sawtooth)."""
    mask = bytearray(size)
    if s.byte_order == "little_endian":
        positions = [(s.start + k) for k in range(s.length)]
    else:
        msb = 8 * (s.start // 8) + (7 - s.start % 8)
        positions = [8 * (q // 8) + (7 - q % 8) for q in range(msb, msb + s.length)]
    for pos in positions:
        mask[pos // 8] |= 1 << (pos % 8)
    return mask


def active_signals(m, mux_value):
    out = []
    for s in m.signals:
        if s.multiplexer_ids is None or mux_value in s.multiplexer_ids:
            out.append(s)
    return out


encode_vectors = []
decode_vectors = []
for m in db.messages:
    mux_sig = next((s for s in m.signals if s.is_multiplexer), None)
    mux_values = sorted({i for s in m.signals for i in (s.multiplexer_ids or [])})
    for _ in range(40):
        values = {}
        if mux_sig is not None:
            mv = rng.choice(mux_values)
            values[mux_sig.name] = mv
            sigs = [s for s in active_signals(m, mv) if s is not mux_sig]
        else:
            sigs = m.signals
        for s in sigs:
            values[s.name] = pick_value(s)
        data = m.encode(values, scaling=True, padding=False, strict=True)
        encode_vectors.append({
            "message": m.name,
            "values": {k: enc(v) for k, v in values.items()},
            "data": data.hex(),
        })
    for _ in range(40):
        data = bytes(rng.getrandbits(8) for _ in range(m.length))
        if mux_sig is not None and rng.random() < 0.7:
            # Steer the selector to a defined page most of the time: take its bits from a
            # cantools-encoded frame holding only that page.
            sel = rng.choice(mux_values)
            page = m.encode({mux_sig.name: sel,
                             **{x.name: 0 for x in active_signals(m, sel) if x is not mux_sig}},
                            strict=False)
            mask = signal_mask(mux_sig, m.length)
            data = bytes((d & ~k & 0xFF) | (p & k) for d, p, k in zip(data, page, mask))
        try:
            decoded = m.decode(data, decode_choices=False, scaling=True, allow_truncated=False)
        except Exception:  # undefined mux page: cantools refuses; keep only decodable
            continue
        decode_vectors.append({
            "message": m.name,
            "data": data.hex(),
            "values": {k: enc(v) for k, v in decoded.items()},
        })

os.makedirs(OUT_DIR, exist_ok=True)
with open(os.path.join(OUT_DIR, "cantools_vectors.dbc"), "w") as f:
    f.write(dbc_text)
with open(os.path.join(OUT_DIR, "cantools_vectors.json"), "w") as f:
    json.dump({
        "generator": "tools/gen_cantools_vectors.py",
        "cantools_version": cantools.__version__,
        "dbc": dbc_text,
        "encode": encode_vectors,
        "decode": decode_vectors,
    }, f, separators=(",", ":"))
    f.write("\n")
print("messages %d, encode vectors %d, decode vectors %d"
      % (len(db.messages), len(encode_vectors), len(decode_vectors)))
