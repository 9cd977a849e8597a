#!/usr/bin/env python3
"""The host side of scripts/embedded-qemu.sh: CSV inputs to the firmware's
binary input file, its binary answers back to CSV, and the cost report.

Numbers cross as IEEE-754 bits, never as decimal text: Python's float()
rounds a decimal correctly, as Rust's parse does, so the target reads
exactly the f64 the host CLI reads; each answer is printed in the shortest
form that parses back to its exact bits (repr).
"""
import csv
import json
import struct
import sys

POINTS = ("mu", "sigma", "d")
CASES = ("ego_speed", "speed", "mu_t", "sigma", "critical_gap", "lane_change_time", "distance")
BUFFER = 4 << 20  # the firmware's input and output buffers (harness.c, INPUT_MAX)


def max_rows(columns):
    """Rows the firmware's buffers hold: 16 header bytes and 8 per value in,
    16 bytes per answer out."""
    return min((BUFFER - 16) // (8 * len(columns)), BUFFER // 16)


def fail(msg):
    print(f"embedded-qemu: {msg}", file=sys.stderr)
    sys.exit(2)


def read_rows(path, columns):
    try:
        f = open(path, newline="", encoding="utf-8")
    except OSError as e:
        fail(f"cannot read {path}: {e.strerror}")
    with f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None:
            fail(f"{path} is empty: it needs a header line with the columns {','.join(columns)}")
        header = [h.strip() for h in header]
        missing = [c for c in columns if c not in header]
        if missing:
            fail(f"{path}: no column {', '.join(missing)} in the header (it needs {','.join(columns)})")
        index = [header.index(c) for c in columns]
        rows, texts = [], []
        for line, rec in enumerate(reader, start=2):
            if not rec or all(not x.strip() for x in rec):
                continue
            if len(rec) != len(header):
                fail(f"{path}:{line}: {len(rec)} fields where the header has {len(header)}")
            try:
                values = [float(rec[k]) for k in index]
            except ValueError:
                fail(f"{path}:{line}: a value in the columns {','.join(columns)} is not a number")
            rows.append(values)
            texts.append([rec[k].strip() for k in index])
            if len(rows) > max_rows(columns):
                fail(f"{path}: more than {max_rows(columns)} rows, which is what the firmware holds; split the file")
        if not rows:
            fail(f"{path} has a header but no rows")
    return rows, texts


def pack(kind, csv_path, out_path):
    columns = POINTS if kind == "points" else CASES
    rows, _ = read_rows(csv_path, columns)
    with open(out_path, "wb") as f:
        f.write(struct.pack("<IIII", 1 if kind == "points" else 2, len(rows), len(columns), 0))
        for r in rows:
            f.write(struct.pack(f"<{len(columns)}d", *r))


def unpack(kind, csv_path, out_bin):
    columns = POINTS if kind == "points" else CASES
    _, texts = read_rows(csv_path, columns)
    data = open(out_bin, "rb").read()
    if len(data) != 16 * len(texts):
        fail(f"the firmware answered {len(data) // 16} of {len(texts)} rows")
    w = csv.writer(sys.stdout, lineterminator="\n")
    w.writerow(list(columns) + ["p"])
    bad = []
    for i, t in enumerate(texts):
        status, _clamped, p = struct.unpack_from("<IId", data, 16 * i)
        if status != 0:
            bad.append((i + 2, status))
            continue
        w.writerow(t + [repr(p)])
    if bad:
        line, status = bad[0]
        what = "point" if kind == "points" else "case"
        fail(
            f"{csv_path}:{line}: the target refused this {what} (reader status {status}: an invalid "
            f"input such as NaN, a negative speed or sigma, d outside [0, 1]); {len(bad)} rows refused in all"
        )


def sizes(path):
    """Section sizes of an ELF, from `arm-none-eabi-size -A` output on stdin."""
    out = {}
    for line in open(path):
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            out[parts[0]] = int(parts[1])
    return out


def report(kind, reader, precision, fw_sizes, none_sizes, stats_path, shift):
    fw, base = sizes(fw_sizes), sizes(none_sizes)
    flash_sections = (".vectors", ".text", ".rodata", ".ARM.exidx", ".data")
    flash = sum(fw.get(s, 0) for s in flash_sections) - sum(base.get(s, 0) for s in flash_sections)
    static = sum(fw.get(s, 0) for s in (".data", ".bss")) - sum(base.get(s, 0) for s in (".data", ".bss"))
    st = {}
    for line in open(stats_path):
        k, _, v = line.strip().partition("=")
        if k:
            st[k] = int(v)
    # Timer ticks of 40 ns; one instruction is 2^shift ns of virtual time.
    per_tick = 40.0 / (1 << shift)
    measured = st["calibration_ticks"] * per_tick
    expected = st["calibration_instructions"]
    if abs(measured - expected) > 0.005 * expected:
        fail(
            f"the instruction count is not trustworthy: a loop of {expected} instructions measured "
            f"{measured:.0f} (QEMU's -icount shift={shift} not in effect?)"
        )
    count = st["count"]
    mean = st["ticks"] * per_tick / count
    worst = st["ticks_max"] * per_tick
    key = "lookup" if kind == "points" else "evaluation"
    other = "evaluation" if key == "lookup" else "lookup"
    flash_detail = {s: fw.get(s, 0) - base.get(s, 0) for s in flash_sections}
    out = {
        "reader": reader,
        "precision": precision,
        "flash_bytes": flash,
        "flash_sections": flash_detail,
        "table_bytes": st["table_bytes"],
        "ram_bytes": static + st["stack_bytes"],
        "ram_static_bytes": static,
        "stack_high_water_bytes": st["stack_bytes"],
        f"instructions_per_{key}": round(mean, 1),
        f"instructions_per_{key}_max": round(worst),
        f"instructions_per_{other}": None,
        "calls": count,
        "calibration": {"instructions": expected, "measured": round(measured, 1)},
        "note": "QEMU (TCG, -icount) counts guest instructions; it is not cycle-accurate, so these are instructions, not cycles",
    }
    print(json.dumps(out), file=sys.stderr)


def main(argv):
    cmd = argv[1] if len(argv) > 1 else ""
    if cmd == "pack" and len(argv) == 5:
        pack(argv[2], argv[3], argv[4])
    elif cmd == "unpack" and len(argv) == 5:
        unpack(argv[2], argv[3], argv[4])
    elif cmd == "report" and len(argv) == 9:
        report(argv[2], argv[3], argv[4], argv[5], argv[6], argv[7], int(argv[8]))
    else:
        fail("hostio.py: pack|unpack KIND CSV FILE, or report KIND READER PRECISION SIZES BASE_SIZES STATS SHIFT")


if __name__ == "__main__":
    main(sys.argv)
