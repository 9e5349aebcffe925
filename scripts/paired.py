#!/usr/bin/env python3
"""Compares two policies map for map from `eval` summaries (summary.json or `eval --json`):
the geometric mean of per-map step ratios, the paired difference of steps (mean +- standard
error) and the maps each needs fewer steps on, as `eval` computes them (steps counted as at
least 1). The two rows must come from the same suite, seeds in the same order.
Usage: scripts/paired.py A.json POLICY_A B.json POLICY_B"""
import json, math, sys

if len(sys.argv) != 5:
    sys.exit(__doc__)


def steps(path, name):
    summary = json.load(open(path))
    for row in summary["policies"]:
        if row["name"] == name:
            return summary["suite"], row["steps"]
    sys.exit(f"{path}: no policy {name!r} (it has {', '.join(r['name'] for r in summary['policies'])})")


(suite_a, a), (suite_b, b) = steps(*sys.argv[1:3]), steps(*sys.argv[3:5])
if suite_a != suite_b or len(a) != len(b):
    sys.exit(f"not the same maps: {suite_a} ({len(a)}) and {suite_b} ({len(b)})")
n = len(a)
geo = math.exp(sum(math.log(max(x, 1) / max(y, 1)) for x, y in zip(a, b)) / n)
d = [x - y for x, y in zip(a, b)]
mean = sum(d) / n
se = (sum((x - mean) ** 2 for x in d) / (n - 1)) ** 0.5 / n**0.5 if n > 1 else float("nan")
print(f"{sys.argv[2]} against {sys.argv[4]} on {n} maps of {suite_a}: geometric mean ratio {geo:.3f}, "
      f"paired difference {mean:+.1f} +- {se:.1f} steps, fewer on {sum(x < 0 for x in d)}, "
      f"more on {sum(x > 0 for x in d)}; means {sum(a) / n:.1f} and {sum(b) / n:.1f}")
