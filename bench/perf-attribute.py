#!/usr/bin/env python3
"""Attribute `perf record -e cpu-clock` samples of a kernel to the gonio function and source
line that inlined them (the innermost frame in crates/brdf/ or crates/simd/src/math.rs), where
`perf report --sort srcline` names only the intrinsic.

Not part of the product (a profiling aid). Needs perf and binutils' addr2line/readelf.

Usage:
  perf record -e cpu-clock -F 10000 -o perf.data BINARY ARGS...
  bench/perf-attribute.py perf.data BINARY [--keep crates/brdf/,crates/simd/src/math.rs]
"""

import argparse
import collections
import re
import subprocess


def load_base(data, binary):
    """(runtime base, file offset) of the binary's executable mapping in the recording."""
    out = subprocess.run(["perf", "script", "-i", data, "--show-mmap-events", "-F", "ip"],
                         capture_output=True, text=True).stdout
    for line in out.splitlines():
        m = re.search(r"\[(0x[0-9a-f]+)\((0x[0-9a-f]+)\) @ (0x[0-9a-f]+) .*r-xp (\S+)", line)
        if m and m.group(4).endswith(binary.split("/")[-1]):
            return int(m.group(1), 16), int(m.group(3), 16)
    raise SystemExit(f"no executable mapping of {binary} in {data}")


def vaddr_shift(binary):
    """p_vaddr − p_offset of the executable LOAD segment."""
    out = subprocess.run(["readelf", "-lW", binary], capture_output=True, text=True).stdout
    for line in out.splitlines():
        f = line.split()
        if f and f[0] == "LOAD" and "E" in f[-2:-1][0]:
            return int(f[2], 16) - int(f[1], 16)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("data")
    ap.add_argument("binary")
    ap.add_argument("--keep", default="crates/brdf/,crates/simd/src/math.rs")
    ap.add_argument("--top", type=int, default=30)
    a = ap.parse_args()
    keep = a.keep.split(",")
    base, off = load_base(a.data, a.binary)
    shift = vaddr_shift(a.binary)
    ips = subprocess.run(["perf", "script", "-i", a.data, "-F", "ip"], capture_output=True,
                         text=True).stdout.split()
    counts = collections.Counter(int(x, 16) for x in ips)
    addrs = list(counts)
    out = subprocess.run(["addr2line", "-a", "-i", "-f", "-C", "-e", a.binary]
                         + [hex(x - base + off + shift) for x in addrs],
                         capture_output=True, text=True).stdout.splitlines()
    blocks, cur, i = [], None, 0
    while i < len(out):
        if out[i].startswith("0x"):
            cur = []
            blocks.append(cur)
            i += 1
        elif cur is not None and i + 1 < len(out):
            cur.append((out[i], out[i + 1]))
            i += 2
        else:
            i += 1
    by_fn, by_line = collections.Counter(), collections.Counter()
    total = sum(counts.values())
    for x, frames in zip(addrs, blocks):
        fn, loc = next(((f, l) for f, l in frames if any(k in l for k in keep)), ("(other)", "?"))
        by_fn[fn.split("<")[0]] += counts[x]
        by_line[re.sub(r".*/crates/", "", loc).split(" ")[0]] += counts[x]
    print(f"{total} samples")
    for title, c in (("by function", by_fn), ("by line", by_line)):
        print(f"\n{title}:")
        for k, v in c.most_common(a.top):
            print(f"  {100 * v / total:5.1f} %  {k}")


if __name__ == "__main__":
    main()
