#!/usr/bin/env python3
"""Compare every number of two results.json files (python3 scripts/compare_results.py OLD NEW),
timing fields aside, independent of the
schema: the multiset of (number) leaves, plus a per-section count."""
import json, sys, math, collections
TIMING = {"seconds", "total_seconds"}
def leaves(v, key=None, out=None):
    if out is None: out = []
    if isinstance(v, dict):
        for k, x in v.items():
            if k in TIMING or k == "schema_version" or k == "threads": continue
            leaves(x, k, out)
    elif isinstance(v, list):
        for x in v: leaves(x, key, out)
    elif isinstance(v, bool) or v is None or isinstance(v, str):
        pass
    elif isinstance(v, (int, float)):
        out.append(float(v))
    return out
a = json.load(open(sys.argv[1])); b = json.load(open(sys.argv[2]))
for sec in ["normal", "limit_cases", "coping", "lock_analysis", "tolerance", "paper", "settings", "model"]:
    la = collections.Counter(leaves(a.get(sec))); lb = collections.Counter(leaves(b.get(sec)))
    only_a = la - lb; only_b = lb - la
    print(f"{sec:14} old {sum(la.values()):7} new {sum(lb.values()):7}  only-old {sum(only_a.values()):6} only-new {sum(only_b.values()):6}")
    if only_a or only_b:
        print("   e.g. old", list(only_a.items())[:6]); print("   e.g. new", list(only_b.items())[:6])
