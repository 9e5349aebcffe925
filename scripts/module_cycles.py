#!/usr/bin/env python3
"""Lists the cycles among the source files of each crate: file A names a module of file B
(`use crate::b::...`, `crate::b::x` in code, `super::b`) and B names A's, directly or through
a longer chain. A crate root (lib.rs, main.rs) and a folder's mod.rs that only declare and
re-export are left out, and comments are ignored.
Usage: scripts/module_cycles.py [ROOT]; exits 1 when a cycle exists."""
import os, re, sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")


def module_of(src, path):
    parts = os.path.relpath(path, src)[:-3].split(os.sep)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return tuple(parts)


def references(code, me):
    """Module paths (tuples) that the code names, before resolution to files."""
    out = []
    for m in re.finditer(r"\b(crate|super|self)((?:::\w+)+)(::\{([^}]*)\})?", code):
        kind, rest, group = m.group(1), m.group(2), m.group(4)
        names = rest.strip(":").split("::")
        base = () if kind == "crate" else (me[:-1] if kind == "super" else me)
        full = base + tuple(names)
        out.append(full)
        if group:
            for item in re.findall(r"(?:^|,)\s*(\w+(?:::\w+)*)", group):
                out.append(full + tuple(item.split("::")))
    return out


found = False
crates = sorted(os.listdir(os.path.join(root, "crates")))
for base in ["xtask/src"] + [f"crates/{c}/src" for c in crates]:
    src = os.path.join(root, base)
    if not os.path.isdir(src):
        continue
    files = {}
    for dirpath, _, names in os.walk(src):
        for f in names:
            if f.endswith(".rs"):
                p = os.path.join(dirpath, f)
                files[module_of(src, p)] = p
    edges = {m: set() for m in files}
    for m, p in files.items():
        if m == () or os.path.basename(p) == "mod.rs":
            continue  # roots declare modules and re-export them
        code = "\n".join(l.split("//")[0] for l in open(p, encoding="utf-8"))
        for ref in references(code, m):
            # the longest prefix that is a file's module
            for k in range(len(ref), 0, -1):
                target = ref[:k]
                if target in files:
                    if target != m and not m[: len(target)] == target:
                        edges[m].add(target)
                    break
    index, low, stack, on, sccs, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted("::".join(c) for c in comp))

    for v in edges:
        if v not in index:
            visit(v)
    for comp in sccs:
        found = True
        print(f"{base}: cycle among {', '.join(comp)}")
if not found:
    print("no module cycles")
sys.exit(1 if found else 0)
