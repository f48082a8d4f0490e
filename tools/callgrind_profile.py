#!/usr/bin/env python3
"""Instructions per call of one function, by the source function they were written in.

Reads a callgrind output file recorded with `--toggle-collect=FUNCTION` (only the costs inside
FUNCTION and what it calls are collected) and prints, per call of FUNCTION, the instructions
of each source function of the project — found from the file and line of every cost, so code
the compiler inlined is charged to the function it was written in, not to the one it was
inlined into — and of each library, then the sums of the parts named in PARTS. The number of
calls is read from the file (`calls=` lines into FUNCTION); `--calls` overrides it.

    tools/callgrind_profile.py callgrind.out --root . --function amb_core::plant::Plant::step

Used by hil/bench-profile. Standard library only.
"""

import argparse
import re
import sys
from collections import defaultdict
from pathlib import Path

FN_DECL = re.compile(r"^\s*(?:pub(?:\([\w:]+\))?\s+)?(?:const\s+)?(?:unsafe\s+)?fn\s+(\w+)")
UNKNOWN_LINE = "line 0"
MACRO_DECL = re.compile(r"^\s*macro_rules!\s*(\w+)")

# Parts of the plant step: (name, predicate on (source label, outer function)). The first
# match wins; the order goes from the specific to the general.
PARTS = [
    ("sensors: noise, quantization, range", lambda s, o: s.startswith(("sensor.rs", "rand_"))
     or "sample_outputs" in o),
    ("coil amplifiers (relay in closed form)", lambda s, o: s.startswith("amplifier.rs")
     or "CoilAmplifier" in o or s in ("libm: log", "libm: exp")),
    ("modal propagation", lambda s, o: "propagate" in s),
    ("gyroscopic G·u", lambda s, o: "gyroscopic" in s),
    ("inner damping (paper, eqs. 6-8)", lambda s, o: s.startswith("inner_damping.rs")),
    ("station gather and scatter", lambda s, o: s.startswith("station.rs")),
    ("sin/cos of the rotor angle", lambda s, o: s.startswith("libm: sincos")),
    ("force laws: AMB, touchdown, unbalance, cross-coupling, faults, damping, gravity",
     lambda s, o: s.startswith(("amb.rs", "touchdown.rs", "imbalance.rs", "cross_coupling.rs",
                                "faults.rs", "bearing.rs", "mod.rs:forces_on_path",
                                "mod.rs:damping_and_gravity", "mod.rs:add_into"))),
]
OTHER = "the rest: step bookkeeping, finite check, kernel dispatch, inlined core library"


class SourceMap:
    """(file, line) → the name of the Rust function the line is in."""

    def __init__(self, root):
        self.root = Path(root).resolve()
        self.cache = {}

    def label(self, path, line):
        p = Path(path)
        if not p.is_absolute():
            return None
        try:
            rel = p.resolve().relative_to(self.root)
        except (ValueError, OSError):
            return None
        if p not in self.cache:
            names, current = [], None
            try:
                text = p.read_text(encoding="utf-8").splitlines()
            except OSError:
                text = []
            for src in text:
                m = FN_DECL.match(src)
                if m:
                    current = m.group(1)
                m = MACRO_DECL.match(src)
                if m:
                    current = m.group(1) + "!"
                names.append(current)
            self.cache[p] = names
        names = self.cache[p]
        if line == 0:
            return UNKNOWN_LINE
        name = names[line - 1] if line <= len(names) else None
        return f"{rel.name}:{name}" if name else f"{rel.name} (outside any function)"


def library_label(path, fn):
    if "sysdeps" in path or "/math/" in path or "libm" in path:
        base = fn.split("_")[0] if fn.startswith("__") is False else fn
        for name in ("sincos", "sin", "cos", "log", "exp", "pow"):
            if name in fn:
                return f"libm: {name}"
        return f"libm: {base}"
    m = re.search(r"/(rand_[a-z]+)-[0-9.]+/", path)
    if m:
        return m.group(1)
    if "/rustc/" in path or "/library/" in path:
        return "core library (inlined)"
    m = re.search(r"/registry/src/[^/]+/([^/]+)/", path)
    if m:
        return m.group(1)
    return Path(path).name or "?"


def parse(out_path, function, source):
    names = {"fl": {}, "fn": {}, "ob": {}}
    kind_of = {"fl": "fl", "fi": "fl", "fe": "fl", "cfi": "fl", "cfl": "fl", "fn": "fn",
               "cfn": "fn", "ob": "ob", "cob": "ob"}
    costs = defaultdict(int)  # (label, outer fn) -> Ir
    calls_into = 0
    file_now = fn_now = None
    inline_file = None
    cfn = None
    skip_next_cost = False
    last_pos = 0
    events_ir = 0
    last_project = {}  # outer fn -> the last project source label charged in it
    with open(out_path, encoding="utf-8", errors="replace") as f:
        for raw in f:
            line = raw.rstrip("\n")
            if not line:
                continue
            head = line[0]
            if head.isdigit() or head in "+-*":
                parts = line.split()
                pos = parts[0]
                if pos == "*":
                    p = last_pos
                elif pos[0] in "+-":
                    p = last_pos + int(pos)
                else:
                    p = int(pos)
                last_pos = p
                if skip_next_cost:
                    skip_next_cost = False
                    continue
                ir = int(parts[events_ir + 1]) if len(parts) > events_ir + 1 else 0
                path = inline_file if inline_file is not None else file_now
                label = source.label(path, p) if path else None
                if label == UNKNOWN_LINE:
                    label = last_project.get(fn_now, "project code, line unknown")
                elif label is not None:
                    last_project[fn_now] = label
                else:
                    label = library_label(path or "?", fn_now or "?")
                    if label == "core library (inlined)" and fn_now in last_project:
                        label = last_project[fn_now]
                costs[(label, fn_now or "?")] += ir
                continue
            key, _, value = line.partition("=")
            if key in kind_of:
                table = names[kind_of[key]]
                m = re.match(r"\((\d+)\)(?: (.*))?$", value)
                if m:
                    if m.group(2) is not None:
                        table[m.group(1)] = m.group(2)
                    name = table.get(m.group(1), "?")
                else:
                    name = value
                if key == "fl":
                    file_now, inline_file = name, None
                elif key in ("fi", "fe"):
                    inline_file = None if name == file_now else name
                elif key == "fn":
                    fn_now, inline_file = name, None
                elif key == "cfn":
                    cfn = name
            elif key == "calls":
                skip_next_cost = True
                if cfn == function:
                    calls_into += int(value.split()[0])
            elif key == "events":
                events = value.split()
                events_ir = events.index("Ir") if "Ir" in events else 0
    return costs, calls_into


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", help="callgrind output file (recorded with --toggle-collect)")
    ap.add_argument("--root", default=".", help="the project's root (its sources are read)")
    ap.add_argument("--function", required=True, help="the toggled function, as callgrind names it")
    ap.add_argument("--calls", type=int, help="calls of FUNCTION (default: read from the file)")
    ap.add_argument("--top", type=int, default=25, help="source functions listed")
    args = ap.parse_args()
    costs, calls = parse(args.out, args.function, SourceMap(args.root))
    calls = args.calls or calls
    if not calls:
        sys.exit(f"callgrind_profile: no call of {args.function} in {args.out} (use --calls)")
    total = sum(costs.values())
    by_label = defaultdict(int)
    by_part = defaultdict(int)
    for (label, outer), ir in costs.items():
        by_label[label] += ir
        part = next((name for name, test in PARTS if test(label, outer)), OTHER)
        by_part[part] += ir
    print(f"{args.function}: {calls} calls, {total / calls:.0f} instructions per call")
    print("  by part:")
    for name, _ in PARTS + [(OTHER, None)]:
        ir = by_part.get(name, 0)
        print(f"    {ir / calls:7.0f}  {100 * ir / total:5.1f} %  {name}")
    print(f"  by source function (top {args.top}; inlined code charged where it was written):")
    for label, ir in sorted(by_label.items(), key=lambda kv: -kv[1])[: args.top]:
        print(f"    {ir / calls:7.0f}  {100 * ir / total:5.1f} %  {label}")


if __name__ == "__main__":
    main()
