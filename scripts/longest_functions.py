#!/usr/bin/env python3
"""Prints the longest Rust functions of the tree (lines from `fn` to its closing brace,
comments and blank lines included). Usage: scripts/longest_functions.py [N] [ROOT]."""
import os, re, sys

n = int(sys.argv[1]) if len(sys.argv) > 1 else 15
root = sys.argv[2] if len(sys.argv) > 2 else os.path.join(os.path.dirname(__file__), "..")
fn_re = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:const\s+|async\s+|unsafe\s+)*fn\s+(\w+)")
rows = []
for top in ["crates", "xtask"]:
    for dirpath, _, files in os.walk(os.path.join(root, top)):
        if "/target" in dirpath or "/fixtures" in dirpath:
            continue
        for f in files:
            if not f.endswith(".rs"):
                continue
            path = os.path.join(dirpath, f)
            lines = open(path, encoding="utf-8").read().split("\n")
            i = 0
            while i < len(lines):
                m = fn_re.match(lines[i])
                if not m:
                    i += 1
                    continue
                depth, started, j = 0, False, i
                while j < len(lines):
                    code = re.sub(r'"(?:\\.|[^"\\])*"', '""', lines[j].split("//")[0])
                    if ";" in code and not started and "{" not in code:
                        break  # a declaration without a body
                    depth += code.count("{") - code.count("}")
                    started = started or "{" in code
                    if started and depth <= 0:
                        rows.append((j - i + 1, os.path.relpath(path, root), m.group(1)))
                        break
                    j += 1
                i += 1
rows.sort(reverse=True)
for length, path, name in rows[:n]:
    print(f"{length:5} {path} {name}")
