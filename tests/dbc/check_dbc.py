#!/usr/bin/env python3
"""Decode a candump log (`candump -l` format) with config/ergometer.dbc using cantools.

Usage: check_dbc.py LOG [--dbc PATH] [--expected JSONL]

For every line: the ID must be a message of the DBC, the length must match, and the
Crc8 signal must equal an independent re-implementation of the protocol CRC
(CRC-8/SAE-J1850 over [id & 0xFF, id >> 8, payload[:-1]]). With --expected (one JSON
object per log line: {"id": int, "signals": {name: value}}), every listed signal must
decode to the expected physical value within half a scale step. Frames with IDs not
in the DBC are reported as unknown (a real candump may contain other traffic) and fail
only with --strict.

Prints `N passed, N failed` and exits non-zero on any failure.
"""
import argparse
import json
import os
import re
import sys

import cantools

LINE = re.compile(
    r"^\((?P<ts>\d+\.\d{6})\)\s+(?P<iface>\S+)\s+(?P<id>[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})"
    r"#(?P<fd>#[0-9A-Fa-f])?(?P<data>[0-9A-Fa-f]*)(\s.*)?$"
)


def crc8_sae_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def protocol_crc(can_id, payload):
    return crc8_sae_j1850(bytes([can_id & 0xFF, (can_id >> 8) & 0xFF]) + payload[:-1])


def main():
    here = os.path.dirname(os.path.realpath(__file__))
    ap = argparse.ArgumentParser()
    ap.add_argument("log")
    ap.add_argument("--dbc", default=os.path.join(here, "..", "..", "config", "ergometer.dbc"))
    ap.add_argument("--expected")
    ap.add_argument("--strict", action="store_true", help="unknown IDs count as failures")
    args = ap.parse_args()

    db = cantools.database.load_file(args.dbc)
    expected = None
    if args.expected:
        with open(args.expected) as f:
            expected = [json.loads(l) for l in f if l.strip()]

    passed = failed = unknown = 0
    per_message = {}
    with open(args.log) as f:
        lines = [l.rstrip("\n") for l in f if l.strip()]
    if expected is not None and len(expected) != len(lines):
        print(f"FAIL: {len(lines)} log lines but {len(expected)} expectations")
        failed += 1
    for i, line in enumerate(lines):
        m = LINE.match(line)
        if not m:
            print(f"FAIL line {i + 1}: not a candump log line: {line!r}")
            failed += 1
            continue
        can_id = int(m.group("id"), 16)
        data = bytes.fromhex(m.group("data"))
        try:
            msg = db.get_message_by_frame_id(can_id)
        except KeyError:
            unknown += 1
            if args.strict:
                print(f"FAIL line {i + 1}: id 0x{can_id:03X} not in the DBC")
                failed += 1
            continue
        problems = []
        if len(data) != msg.length:
            problems.append(f"length {len(data)} != DBC {msg.length}")
        else:
            sig = msg.decode(data, decode_choices=False, scaling=True)
            if sig["Crc8"] != protocol_crc(can_id, data):
                problems.append(
                    f"Crc8 {sig['Crc8']:#04x} != computed {protocol_crc(can_id, data):#04x}"
                )
            if expected is not None and i < len(expected):
                exp = expected[i]
                if exp["id"] != can_id:
                    problems.append(f"expected id 0x{exp['id']:03X}")
                for name, want in exp["signals"].items():
                    s = msg.get_signal_by_name(name)
                    got = sig[name]
                    tol = abs(s.scale) / 2 + 1e-9
                    if abs(got - want) > tol:
                        problems.append(f"{name} = {got} != expected {want}")
        if problems:
            print(f"FAIL line {i + 1} ({msg.name}): " + "; ".join(problems))
            failed += 1
        else:
            passed += 1
            per_message[msg.name] = per_message.get(msg.name, 0) + 1
    for name in sorted(per_message):
        print(f"  {name}: {per_message[name]} frames decoded")
    if unknown:
        print(f"  {unknown} frames with IDs not in the DBC")
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 and passed > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
