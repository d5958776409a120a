#!/usr/bin/env python3
"""Markdown tables from `gonio bench paper --json` output (for BENCHMARKS.md).

Usage: python3 bench/summarize.py bench/results/paper.json
"""
import json
import sys

doc = json.load(open(sys.argv[1]))
R = doc["results"]


def pick(**kw):
    return [r for r in R if all(r.get(k) == v for k, v in kw.items())]


def one(**kw):
    rows = pick(**kw)
    return rows[0] if rows else None


def table(kernel, calls, directions=None, extra=None):
    extra = extra or {}
    base = one(kernel=kernel, impl="scalar-reference", calls=calls, directions=directions, **extra)
    out = ["| impl | level | lanes | ns/call | × scalar reference |", "|---|---|---|---|---|"]
    rows = [base] + pick(kernel=kernel, impl="paper", calls=calls, directions=directions, **extra) + [
        r for r in pick(kernel=kernel, impl="best", calls=calls, directions=directions, **extra)
        if r.get("trig", "accurate") in ("fast", "accurate")]
    for r in rows:
        if r is None:
            continue
        label = r["impl"] + (f" ({r['trig']})" if "trig" in r and kernel in ("acos", "atan2") else "")
        out.append(f"| {label} | {r['level']} | {r['lanes']} | {r['ns_per_call']:.3f} | {base['ns_per_call'] / r['ns_per_call']:.1f} |")
    return "\n".join(out)


print("machine:", json.dumps(doc["machine"]))
print("\n### acos, 10M calls\n")
print(table("acos", 10_000_000))
print("\n### atan2, 10M calls\n")
print(table("atan2", 10_000_000))
for axis in sorted({r["axis"] for r in pick(kernel="search")}):
    calls = max(r["calls"] for r in pick(kernel="search", axis=axis))
    print(f"\n### search: {axis}, {calls:.0e} calls\n")
    print(table("search", calls, extra={"axis": axis}))
for k in ("brdf4d", "brdf3d"):
    for d in ("coherent", "incoherent"):
        print(f"\n### {k}, {d}, 1e6 calls\n")
        print(table(k, 1_000_000, d))
    print(f"\n### {k} variants at the widest level, 1e5 calls\n")
    print("| gather | trig | sorted | coherent ns | incoherent ns |\n|---|---|---|---|---|")
    seen = set()
    for r in pick(kernel=k, calls=100_000, directions="coherent"):
        if r["impl"] not in ("variant", "best") or r["lanes"] != max(x["lanes"] for x in R):
            continue
        key = (r["gather"], r["trig"], r["sort"], r["search"])
        if key in seen:
            continue
        seen.add(key)
        inc = one(kernel=k, calls=100_000, directions="incoherent", impl=r["impl"], lanes=r["lanes"], gather=r["gather"], trig=r["trig"], sort=r["sort"], search=r["search"])
        name = r["gather"] + (" (paper search)" if r["search"] == "paper" else "")
        print(f"| {name}{' **default**' if r['impl'] == 'best' else ''} | {r['trig']} | {r['sort']} | {r['ns_per_call']:.2f} | {inc['ns_per_call']:.2f} |")
print("\n### fast-math errors\n")
print("| function | trig | max error (rad) | bound | values |\n|---|---|---|---|---|")
for e in doc["fast_math_errors"]:
    print(f"| {e['function']} | {e['trig']} | {e['max_error_rad']:.3e} | {e['bound_rad']:.0e} | {e['values']} |")
