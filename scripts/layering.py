#!/usr/bin/env python3
"""Checks the layering table of docs/design.md ("Direction of dependencies") against the
crates' Cargo.toml: each crate's gridnav dependencies ([dependencies], not dev or build) are
exactly those its row names, and gridnav-test-support is nobody's normal dependency.
Usage: scripts/layering.py [ROOT]; exits 1 on a difference."""
import os, re, sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")


def table(design):
    """{crate: set of the gridnav crates its row names} from the rows `| gridnav-x | a, b |`."""
    rows = {}
    for line in open(design):
        m = re.match(r"\|\s*`?(gridnav-[\w-]+|xtask)`?\s*\|\s*([^|]*)\|", line)
        if m:
            names = {n.strip().strip("`") for n in m.group(2).split(",")} - {"", "none"}
            rows[m.group(1)] = {n if n.startswith("gridnav-") else f"gridnav-{n}" for n in names}
    return rows


def dependencies(manifest):
    """The gridnav crates of a Cargo.toml's [dependencies] section."""
    deps, section = set(), None
    for line in open(manifest):
        line = line.strip()
        m = re.match(r"\[(.+)\]$", line)
        if m:
            section = m.group(1)
            continue
        m = re.match(r"(gridnav-[\w-]+)\s*(\.workspace|=)", line)
        if m and section == "dependencies":
            deps.add(m.group(1))
    return deps


rows = table(os.path.join(root, "docs", "design.md"))
crates = {}
for c in sorted(os.listdir(os.path.join(root, "crates"))):
    path = os.path.join(root, "crates", c, "Cargo.toml")
    if os.path.isfile(path):
        name = re.search(r'^name\s*=\s*"([^"]+)"', open(path).read(), re.M).group(1)
        crates[name] = dependencies(path)
crates["xtask"] = dependencies(os.path.join(root, "xtask", "Cargo.toml"))
bad = False
for name, deps in crates.items():
    if name not in rows:
        print(f"docs/design.md's layering table has no row for {name}")
        bad = True
    elif rows[name] != deps:
        print(f"{name}: docs/design.md says {sorted(rows[name]) or 'none'}, Cargo.toml has {sorted(deps) or 'none'}")
        bad = True
    if "gridnav-test-support" in deps:
        print(f"{name} depends on gridnav-test-support outside [dev-dependencies]")
        bad = True
for name in rows.keys() - crates.keys():
    print(f"docs/design.md's layering table names {name}, which is no crate")
    bad = True
if bad:
    sys.exit(1)
print(f"layering as docs/design.md draws it ({len(crates)} crates)")
