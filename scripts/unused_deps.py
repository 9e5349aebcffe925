#!/usr/bin/env python3
"""Lists the dependencies a crate of the workspace declares and never names in its code.

For each member's Cargo.toml, every entry of [dependencies] (searched in src/ and build.rs)
and [dev-dependencies] (searched in src/, tests/, benches/ and examples/) must appear as a
word in that code (`serde::`, `use rand`, `#[derive(thiserror::Error)]`, `proptest!`; a
hyphen read as an underscore). A dependency that only turns on features of another, or is
named in a feature, is listed under [package.metadata.unused-ok] with its reason.
Exit status 1 when one is unused. Usage: scripts/unused_deps.py [ROOT]"""
import os, re, sys

try:
    import tomllib
except ImportError:  # Python before 3.11: the few tables read here, by a small reader
    tomllib = None


def load(path):
    """The tables of a Cargo.toml this script reads: [workspace] members, [dependencies],
    [dev-dependencies] and [package.metadata.unused-ok] (names only, and `package = ...`)."""
    if tomllib:
        return tomllib.load(open(path, "rb"))
    text = open(path, encoding="utf-8").read()
    data, table = {}, None
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if m := re.fullmatch(r"\[([\w.-]+)\]", line):
            table = data
            for key in m.group(1).split("."):
                table = table.setdefault(key, {})
        elif m := re.match(r"([\w-]+)(\.workspace)?\s*=\s*(.*)", line):
            name, value = m.group(1), m.group(3)
            pkg = re.search(r'package\s*=\s*"([^"]+)"', value)
            table[name] = {"package": pkg.group(1)} if pkg else value
    members = re.search(r"members\s*=\s*\[(.*?)\]", text, re.S)
    if members:
        data.setdefault("workspace", {})["members"] = re.findall(r'"([^"]+)"', members.group(1))
    return data


root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
workspace = load(os.path.join(root, "Cargo.toml"))
unused = []


def code(folder, subdirs, files=()):
    text = []
    for sub in subdirs:
        for dirpath, _, names in os.walk(os.path.join(folder, sub)):
            text += [open(os.path.join(dirpath, n), encoding="utf-8").read() for n in names if n.endswith(".rs")]
    text += [open(os.path.join(folder, f), encoding="utf-8").read() for f in files if os.path.exists(os.path.join(folder, f))]
    return "\n".join(text)


for member in workspace["workspace"]["members"]:
    folder = os.path.join(root, member)
    manifest = load(os.path.join(folder, "Cargo.toml"))
    allowed = manifest.get("package", {}).get("metadata", {}).get("unused-ok", {})
    for table, subdirs in [("dependencies", ["src"]), ("dev-dependencies", ["src", "tests", "benches", "examples"])]:
        text = code(folder, subdirs, ["build.rs"])
        for name, spec in manifest.get(table, {}).items():
            ident = (spec.get("package", name) if isinstance(spec, dict) else name).replace("-", "_")
            ident = name.replace("-", "_") if isinstance(spec, dict) and "package" in spec else ident
            if name in allowed or re.search(rf"\b{re.escape(ident)}\b", text):
                continue
            unused.append(f"{member}/Cargo.toml [{table}] {name}")
for line in unused:
    print(f"unused: {line}")
if not unused:
    print("no unused dependencies")
sys.exit(1 if unused else 0)
