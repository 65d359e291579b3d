#!/usr/bin/env python3
"""Writes the TDMS test fixtures of this folder, and what npTDMS reads from them.

    pip install npTDMS numpy
    python3 tests/data/tdms/make_fixtures.py            # fixtures + expected JSON
    python3 tests/data/tdms/make_fixtures.py --expect DIR   # expected JSON only, for
                                                            # every *.tdms in DIR

`basic.tdms` is written by npTDMS's own TdmsWriter. The others are built
byte by byte here (TdmsWriter cannot write them): big-endian and interleaved
segments, incremental metadata, DAQmx raw data with scalers and digital
lines, a last segment cut short by a crash. For each FILE.tdms,
FILE.expected.json holds what npTDMS (the reference reader) reads: file,
group and channel properties, every channel's values and length, waveform
timing. The Rust test `tests/it/tdms.rs` checks that wtdaq reads the same.

Values in the JSON: numbers as numbers, NaN as null, timestamps as
{"unix_s": seconds since 1970}, strings as strings.
"""

import json
import math
import os
import struct
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))

TOC_META, TOC_NEW_LIST, TOC_RAW, TOC_INTERLEAVED, TOC_BE, TOC_DAQMX = 2, 4, 8, 32, 64, 128
T_I8, T_I16, T_I32, T_I64, T_U8, T_U16, T_U32, T_U64, T_F32, T_F64 = 1, 2, 3, 4, 5, 6, 7, 8, 9, 10
T_STR, T_BOOL, T_TS, T_DAQMX = 0x20, 0x21, 0x44, 0xFFFFFFFF
FMT = {T_I8: "b", T_I16: "h", T_I32: "i", T_I64: "q", T_U8: "B", T_U16: "H", T_U32: "I", T_U64: "Q",
       T_F32: "f", T_F64: "d", T_BOOL: "?"}
SIZE = {T_I8: 1, T_I16: 2, T_I32: 4, T_I64: 8, T_U8: 1, T_U16: 2, T_U32: 4, T_U64: 8, T_F32: 4,
        T_F64: 8, T_BOOL: 1, T_TS: 16}
LV_EPOCH = 2082844800  # seconds from 1904-01-01 to 1970-01-01


class Seg:
    """Builds one segment in one byte order."""

    def __init__(self, be=False):
        self.e = ">" if be else "<"
        self.be = be

    def u32(self, v):
        return struct.pack(self.e + "I", v)

    def u64(self, v):
        return struct.pack(self.e + "Q", v)

    def s(self, text):
        b = text.encode("utf-8")
        return self.u32(len(b)) + b

    def ts(self, unix_s):
        secs = math.floor(unix_s)
        frac = int(round((unix_s - secs) * 2**64)) & (2**64 - 1)
        secs += LV_EPOCH
        if self.be:
            return struct.pack(">qQ", secs, frac)
        return struct.pack("<Qq", frac, secs)

    def prop(self, name, ty, value):
        if ty == T_STR:
            v = self.s(value)
        elif ty == T_TS:
            v = self.ts(value)
        else:
            v = struct.pack(self.e + FMT[ty], value)
        return self.s(name) + self.u32(ty) + v

    def props(self, plist):
        return self.u32(len(plist)) + b"".join(self.prop(*p) for p in plist)

    def obj(self, path, index, plist=()):
        """index: None (no data), 0 (same as before), bytes (a raw data index)."""
        if index is None:
            ix = self.u32(0xFFFFFFFF)
        elif index == 0:
            ix = self.u32(0)
        else:
            ix = index
        return self.s(path) + ix + self.props(list(plist))

    def index(self, ty, count, str_bytes=None):
        body = self.u32(ty) + self.u32(1) + self.u64(count)
        if ty == T_STR:
            body += self.u64(str_bytes)
        return self.u32(len(body) + 4) + body

    def daqmx_index(self, count, scalers, widths, digital=False, ty=T_DAQMX):
        body = self.u32(0x126A if digital else 0x1269) + self.u32(ty) + self.u32(1) + self.u64(count)
        body += self.u32(len(scalers))
        for (daqmx_type, buf, offset, scale_id) in scalers:
            body += self.u32(daqmx_type) + self.u32(buf) + self.u32(offset)
            body += (b"\x00" if digital else self.u32(0)) + self.u32(scale_id)
        body += self.u32(len(widths)) + b"".join(self.u32(w) for w in widths)
        return body

    def values(self, ty, vals):
        if ty == T_TS:
            return b"".join(self.ts(v) for v in vals)
        return struct.pack(self.e + FMT[ty] * len(vals), *vals)

    def strings(self, vals):
        bs = [v.encode("utf-8") for v in vals]
        ends, n = [], 0
        for b in bs:
            n += len(b)
            ends.append(n)
        return b"".join(self.u32(x) for x in ends) + b"".join(bs)

    def build(self, toc, objects, data=b"", cut_next_offset=False):
        meta = b""
        if objects is not None:
            meta = self.u32(len(objects)) + b"".join(objects)
            toc |= TOC_META
        if data:
            toc |= TOC_RAW
        if self.be:
            toc |= TOC_BE
        nxt = 0xFFFFFFFFFFFFFFFF if cut_next_offset else len(meta) + len(data)
        lead = b"TDSm" + struct.pack("<I", toc) + self.u32(4713) + self.u64(nxt) + self.u64(len(meta))
        return lead + meta + data


def write(name, data):
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)


def basic():
    """Every numeric type, booleans, timestamps, strings, waveform timing, in
    three segments written by npTDMS's TdmsWriter."""
    from nptdms import TdmsWriter, RootObject, GroupObject, ChannelObject

    start = np.datetime64("2024-03-05T10:20:30.250000", "us")
    root = RootObject(properties={"name": "basic fixture", "author": "wtdaq tests", "run_no": np.int32(7),
                                  "created": start})
    group = GroupObject("Measured", properties={"tunnel": "NCSU subsonic", "q_nominal_pa": 450.5})
    n = 25
    t = np.arange(n)
    with TdmsWriter(os.path.join(HERE, "basic.tdms")) as w:
        for k in range(3):
            i = t + k * n
            chans = [
                ChannelObject("Measured", "fx", np.sin(i / 7.0) * 12.5,
                              properties={"unit_string": "N", "wf_start_time": start, "wf_increment": 1e-4,
                                          "wf_start_offset": 0.0, "wf_samples": np.int32(n)}),
                ChannelObject("Measured", "f32", (i * 0.5).astype(np.float32), properties={"unit_string": "V"}),
                ChannelObject("Measured", "i8", (i % 200 - 100).astype(np.int8)),
                ChannelObject("Measured", "i16", (i * 1000 - 30000).astype(np.int16)),
                ChannelObject("Measured", "i32", (i * 100000 - 2**31 + 5).astype(np.int32)),
                ChannelObject("Measured", "i64", (i * 2**40 - 2**50).astype(np.int64)),
                ChannelObject("Measured", "u8", (i % 256).astype(np.uint8)),
                ChannelObject("Measured", "u16", (i * 800).astype(np.uint16)),
                ChannelObject("Measured", "u32", (i * 50000000).astype(np.uint32)),
                ChannelObject("Measured", "u64", (i * 2**45).astype(np.uint64)),
                ChannelObject("Measured", "flag", (i % 3 == 0)),
                ChannelObject("Measured", "when", start + (i * 1000).astype("timedelta64[us]")),
                ChannelObject("Notes", "text", ["note %d: é ü" % x for x in i]),
            ]
            if k == 0:
                w.write_segment([root, group] + chans)
            else:
                w.write_segment(chans)


def incremental():
    """Incremental metadata: a segment with no metadata, "same as before"
    and "no data" indices, a new object appended, a changed index, a
    property changed later, a new object list, several chunks in a segment."""
    s = Seg()
    a, b, c = "/'G'/'a'", "/'G'/'b'", "/'G'/'c'"
    out = s.build(TOC_NEW_LIST, [
        s.obj("/", None, [("title", T_STR, "incremental")]),
        s.obj("/'G'", None, [("g_prop", T_I32, 1)]),
        s.obj(a, s.index(T_F64, 3), [("unit_string", T_STR, "Pa"), ("wf_increment", T_F64, 0.5)]),
        s.obj(b, s.index(T_I32, 2)),
    ], s.values(T_F64, [1.0, 2.0, 3.0]) + s.values(T_I32, [10, 20]))
    # No metadata: the same layout, two chunks.
    out += s.build(0, None, s.values(T_F64, [4.0, 5.0, 6.0]) + s.values(T_I32, [30, 40])
                   + s.values(T_F64, [7.0, 8.0, 9.0]) + s.values(T_I32, [50, 60]))
    # a: same as before, with a changed property; b: no data; c: new, appended.
    out += s.build(0, [
        s.obj(a, 0, [("unit_string", T_STR, "kPa")]),
        s.obj(b, None),
        s.obj(c, s.index(T_U16, 2), [("unit_string", T_STR, "count")]),
    ], s.values(T_F64, [10.0, 11.0, 12.0]) + s.values(T_U16, [1, 2]))
    # A new object list: b (its old index) then a with a new index.
    out += s.build(TOC_NEW_LIST, [
        s.obj(b, 0),
        s.obj(a, s.index(T_F64, 1)),
        s.obj("/'G'", None, [("g_prop", T_I32, 2)]),
    ], s.values(T_I32, [70, 80]) + s.values(T_F64, [13.0]))
    # Metadata only, no raw data: a property on c.
    out += s.build(0, [s.obj(c, None, [("late", T_STR, "set after the data")])])
    write("incremental.tdms", out)


def interleaved_big_endian():
    """Interleaved raw data in big-endian segments, then a little-endian
    contiguous segment of the same channels; a big-endian timestamp channel."""
    be = Seg(be=True)
    x, y, z = "/'Tunnel'/'q_pa'", "/'Tunnel'/'t_k'", "/'Tunnel'/'n'"
    rows = [(101.5 + k, 293.0 + 0.1 * k, k - 2) for k in range(6)]
    inter = b"".join(be.values(T_F64, [r[0]]) + be.values(T_F32, [r[1]]) + be.values(T_I16, [r[2]]) for r in rows)
    out = be.build(TOC_NEW_LIST | TOC_INTERLEAVED, [
        be.obj("/", None, [("byte_order", T_STR, "big"), ("start", T_TS, 1700000000.125)]),
        be.obj("/'Tunnel'", None),
        be.obj(x, be.index(T_F64, 3), [("unit_string", T_STR, "Pa"), ("wf_increment", T_F64, 0.01),
                                       ("wf_start_time", T_TS, 1700000000.5)]),
        be.obj(y, be.index(T_F32, 3)),
        be.obj(z, be.index(T_I16, 3)),
    ], inter)
    # Same layout, no metadata, one more interleaved chunk.
    rows2 = [(200.0 + k, 300.0, 9 + k) for k in range(3)]
    out += be.build(TOC_INTERLEAVED, None, b"".join(
        be.values(T_F64, [r[0]]) + be.values(T_F32, [r[1]]) + be.values(T_I16, [r[2]]) for r in rows2))
    # A timestamp channel, big-endian, contiguous.
    out += be.build(0, [be.obj("/'Tunnel'/'stamp'", be.index(T_TS, 2))],
                    be.values(T_F64, [1.0, 2.0, 3.0]) + be.values(T_F32, [4.0, 5.0, 6.0])
                    + be.values(T_I16, [7, 8, 9]) + be.values(T_TS, [1700000001.25, 1700000002.75]))
    # Little-endian, contiguous, new list with x only.
    le = Seg()
    out += le.build(TOC_NEW_LIST, [le.obj(x, le.index(T_F64, 2))], le.values(T_F64, [-1.0, -2.0]))
    write("interleaved_big_endian.tdms", out)


def daqmx():
    """DAQmx raw data: i16 samples of two channels in one raw buffer, an i32
    channel in a second buffer; linear and polynomial NI scaling to volts and
    newtons; a second segment without metadata, a third with "same as before"."""
    s = Seg()
    n = 4
    g = "/'Dev1'"
    common = [("NI_Scaling_Status", T_STR, "unscaled"), ("NI_Number_Of_Scales", T_U32, 2),
              ("wf_increment", T_F64, 1e-4), ("wf_start_time", T_TS, 1700000000.0)]
    ai0 = common + [("unit_string", T_STR, "V"), ("NI_Scale[1]_Scale_Type", T_STR, "Linear"),
                    ("NI_Scale[1]_Linear_Slope", T_F64, 10.0 / 32768), ("NI_Scale[1]_Linear_Y_Intercept", T_F64, 0.01),
                    ("NI_Scale[1]_Linear_Input_Source", T_U32, 0)]
    ai1 = common + [("unit_string", T_STR, "N"), ("NI_Scale[1]_Scale_Type", T_STR, "Polynomial"),
                    ("NI_Scale[1]_Polynomial_Coefficients_Size", T_U32, 3),
                    ("NI_Scale[1]_Polynomial_Coefficients[0]", T_F64, -0.5),
                    ("NI_Scale[1]_Polynomial_Coefficients[1]", T_F64, 0.002),
                    ("NI_Scale[1]_Polynomial_Coefficients[2]", T_F64, 1e-7),
                    ("NI_Scale[1]_Polynomial_Input_Source", T_U32, 0)]
    ai2 = common + [("unit_string", T_STR, "V"), ("NI_Scale[1]_Scale_Type", T_STR, "Linear"),
                    ("NI_Scale[1]_Linear_Slope", T_F64, 1e-6), ("NI_Scale[1]_Linear_Y_Intercept", T_F64, 0.0),
                    ("NI_Scale[1]_Linear_Input_Source", T_U32, 0)]
    widths = [4, 4]

    def data(k):
        buf0 = b"".join(s.values(T_I16, [1000 * j + k - 3000, -500 * j - k]) for j in range(n))
        buf1 = b"".join(s.values(T_I32, [123456 * j - 7 * k]) for j in range(n))
        return buf0 + buf1

    out = s.build(TOC_NEW_LIST | TOC_DAQMX, [
        s.obj("/", None, [("name", T_STR, "daqmx")]),
        s.obj(g, None),
        s.obj(g + "/'ai0'", s.daqmx_index(n, [(3, 0, 0, 0)], widths), ai0),
        s.obj(g + "/'ai1'", s.daqmx_index(n, [(3, 0, 2, 0)], widths), ai1),
        s.obj(g + "/'ai2'", s.daqmx_index(n, [(5, 1, 0, 0)], widths), ai2),
    ], data(0))
    out += s.build(TOC_DAQMX, None, data(1) + data(2))
    out += s.build(TOC_DAQMX, [s.obj(g + "/'ai0'", 0), s.obj(g + "/'ai1'", 0), s.obj(g + "/'ai2'", 0)], data(3))
    write("daqmx.tdms", out)


def daqmx_digital():
    """DAQmx digital-line scalers: three lines, bits of a u32 sample."""
    s = Seg()
    g = "/'Dig'"
    samples = [0b000, 0b001, 0b010, 0b111, 0b100, 0b110]
    out = s.build(TOC_NEW_LIST | TOC_DAQMX, [
        s.obj("/", None),
        s.obj(g, None),
        s.obj(g + "/'line0'", s.daqmx_index(len(samples), [(4, 0, 0, 0)], [4], digital=True)),
        s.obj(g + "/'line1'", s.daqmx_index(len(samples), [(4, 0, 1, 0)], [4], digital=True)),
        s.obj(g + "/'line2'", s.daqmx_index(len(samples), [(4, 0, 2, 0)], [4], digital=True)),
    ], s.values(T_U32, samples))
    write("daqmx_digital.tdms", out)


def truncated():
    """A recording cut short by a crash: two whole segments, then a last one
    whose length was never written and whose raw data stops part-way."""
    s = Seg()
    a, b = "/'Log'/'v0'", "/'Log'/'v1'"
    out = s.build(TOC_NEW_LIST, [
        s.obj("/", None), s.obj("/'Log'", None),
        s.obj(a, s.index(T_F64, 4), [("wf_increment", T_F64, 0.001)]),
        s.obj(b, s.index(T_F64, 4)),
    ], s.values(T_F64, [0.0, 0.1, 0.2, 0.3]) + s.values(T_F64, [1.0, 1.1, 1.2, 1.3]))
    out += s.build(0, None, s.values(T_F64, [0.4, 0.5, 0.6, 0.7]) + s.values(T_F64, [1.4, 1.5, 1.6, 1.7]))
    # The crash: next-segment offset never written, v0 whole, v1 two values and a half.
    last = s.build(0, None, s.values(T_F64, [0.8, 0.9, 1.0, 1.1]) + s.values(T_F64, [1.8, 1.9, 2.0, 2.1]),
                   cut_next_offset=True)
    out += last[:len(last) - 8 * 2 - 3]
    write("truncated.tdms", out)


def loadcell():
    """A load-cell log as a DAQmx task writes it: six i16 channels in one raw
    buffer, linear scaling to N and N·m, 1 kHz waveform timing, two segments."""
    s = Seg()
    n = 25
    names = [("Fx", "N"), ("Fy", "N"), ("Fz", "N"), ("Tx", "N·m"), ("Ty", "N·m"), ("Tz", "N·m")]
    g = "/'Load cell'"
    objs = [s.obj("/", None, [("name", T_STR, "loadcell fixture")]), s.obj(g, None)]
    for k, (name, unit) in enumerate(names):
        objs.append(s.obj(g + "/'" + name + "'", s.daqmx_index(n, [(3, 0, 2 * k, 0)], [12]), [
            ("unit_string", T_STR, unit), ("wf_increment", T_F64, 0.001), ("wf_start_time", T_TS, 1700000000.0),
            ("NI_Scaling_Status", T_STR, "unscaled"), ("NI_Number_Of_Scales", T_U32, 2),
            ("NI_Scale[1]_Scale_Type", T_STR, "Linear"), ("NI_Scale[1]_Linear_Slope", T_F64, 0.01 * (k + 1)),
            ("NI_Scale[1]_Linear_Y_Intercept", T_F64, 0.5 * k), ("NI_Scale[1]_Linear_Input_Source", T_U32, 0)]))

    def rows(seg):
        return b"".join(s.values(T_I16, [(seg * n + i) * (k + 1) - 40 * k for k in range(6)]) for i in range(n))

    out = s.build(TOC_NEW_LIST | TOC_DAQMX, objs, rows(0))
    out += s.build(TOC_DAQMX, None, rows(1))
    write("loadcell.tdms", out)


def gauges():
    """Six bridge volts as a DAQ F/T set-up logs them (g0 … g5, float64, 200 Hz,
    two segments, the second without metadata), made from a known load through
    the inverse of calibration/sim-gamma-si-130-10.cal: 0.5 s wind off, a ramp,
    then a steady load. Properties of every type a LabVIEW log carries."""
    cal = os.path.join(HERE, "..", "..", "..", "calibration", "sim-gamma-si-130-10.cal")
    text = open(cal, encoding="utf-8").read()
    m = np.zeros((6, 6))
    for i, axis in enumerate(["Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]):
        el = text[text.index('<Axis Name="%s"' % axis):]
        el = el[:el.index("/>")]
        attr = lambda k: el[el.index(k + '="') + len(k) + 2:].split('"')[0]
        m[i] = [float(v) / float(attr("scale")) for v in attr("values").split()]
    rate, n = 200.0, 240
    load = np.array([12.0, -1.5, 30.0, 0.4, -0.8, 0.1])  # N, N·m at the hold
    bias = np.array([0.012, -0.034, 0.021, 0.005, -0.017, 0.029])  # V
    rng = np.random.RandomState(7)
    t = np.arange(n) / rate
    ramp = np.clip((t - 0.5) / 0.2, 0.0, 1.0)
    volts = bias + np.outer(ramp, np.linalg.solve(m, load)) + rng.normal(0.0, 20e-6, (n, 6))
    start = 1765000000.25
    s = Seg()
    g = "/'Gauges'"
    objs = [s.obj("/", None, [("name", T_STR, "gauges fixture"), ("author", T_STR, "wtdaq make_fixtures.py"),
                              ("datetime", T_TS, start), ("fixture_version", T_I32, 1),
                              ("sample_count", T_U64, n), ("air_temperature_c", T_F64, 21.5),
                              ("wind_on", T_BOOL, True)]),
            s.obj(g, None, [("description", T_STR, "SI-130-10 bridge outputs"), ("excitation_v", T_F64, 10.0),
                            ("gauges", T_U8, 6), ("lowpass_hz", T_F32, 50.0)])]
    half = n // 2
    for k in range(6):
        objs.append(s.obj(g + "/'SG%d'" % k, s.index(T_F64, half), [
            ("unit_string", T_STR, "V"), ("wf_increment", T_F64, 1.0 / rate), ("wf_start_time", T_TS, start),
            ("wf_start_offset", T_F64, 0.0), ("wf_samples", T_I32, half), ("NI_ChannelName", T_STR, "Dev1/ai%d" % k),
            ("gauge", T_I8, k), ("zero_offset_v", T_F64, float("nan"))]))

    def block(rows):
        return b"".join(s.values(T_F64, list(volts[rows, k])) for k in range(6))

    out = s.build(TOC_NEW_LIST, objs, block(slice(0, half)))
    out += s.build(0, None, block(slice(half, n)))
    write("gauges.tdms", out)


def to_json_value(v):
    from nptdms.timestamp import TdmsTimestamp
    if isinstance(v, TdmsTimestamp):
        return {"unix_s": (v.seconds - LV_EPOCH) + v.second_fractions / 2**64}
    if isinstance(v, np.datetime64):
        return {"unix_s": float((v - np.datetime64("1970-01-01T00:00:00", "us")) / np.timedelta64(1, "us")) / 1e6}
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return None if math.isnan(f) else f
    return str(v)


def expect(path):
    """What npTDMS reads from a file, as JSON beside it."""
    from nptdms import TdmsFile
    f = TdmsFile.read(path)
    out = {
        "reader": "npTDMS",
        "properties": {k: to_json_value(v) for k, v in f.properties.items()},
        "groups": [],
        "channels": [],
    }
    for g in f.groups():
        out["groups"].append({"name": g.name, "properties": {k: to_json_value(v) for k, v in g.properties.items()}})
        for c in g.channels():
            try:
                data = c[:]
            except Exception:
                # DAQmx data without NI scaling: npTDMS gives it as raw_data.
                data = c.raw_data
            if c.data_type.__name__ == "TimeStamp":
                vals = [to_json_value(np.datetime64(x, "us")) for x in data]
            else:
                vals = [to_json_value(x) for x in data]
            out["channels"].append({
                "group": g.name,
                "name": c.name,
                "len": len(c),
                "properties": {k: to_json_value(v) for k, v in c.properties.items()},
                "values": vals,
            })
    dest = os.path.splitext(path)[0] + ".expected.json"
    with open(dest, "w") as fh:
        json.dump(out, fh, indent=1, ensure_ascii=False)
        fh.write("\n")


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--expect":
        d = sys.argv[2]
        for name in sorted(os.listdir(d)):
            if name.endswith(".tdms"):
                expect(os.path.join(d, name))
        return
    basic()
    incremental()
    interleaved_big_endian()
    daqmx()
    daqmx_digital()
    truncated()
    loadcell()
    gauges()
    for name in sorted(os.listdir(HERE)):
        if name.endswith(".tdms"):
            expect(os.path.join(HERE, name))


if __name__ == "__main__":
    main()
