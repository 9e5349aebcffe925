#!/usr/bin/env python3
"""The public surface of each library crate: its public modules (`pub mod` in lib.rs), the
names its root re-exports (`pub use`), and the public items (`pub fn|struct|enum|trait|const|
static|type` at a module's top level, not `pub(crate)`) in the files a user can reach, i.e.
the crate root and its public modules. Items re-exported at the root from a public module
have two paths; the count of those is printed too. A front crate's `pub use gridnav_x::*`
counts every name at that crate's root. Comments are ignored.
Usage: scripts/public_surface.py [ROOT]"""
import os, re, sys

root = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..")
ITEM = re.compile(r"^pub (?:unsafe )?(?:fn|struct|enum|trait|const|static|type|mod) (\w+)", re.M)


def strip_comments(code):
    return re.sub(r"//[^\n]*", "", code)


def reexports(code):
    """Names a `pub use` brings in, with the module path they come from."""
    out = []
    for m in re.finditer(r"^pub use ([\w:]+)(?:::\{([^;]*)\})?;", code, re.M | re.S):
        path, group = m.group(1), m.group(2)
        if group is None:
            parts = path.split("::")
            out.append((parts[0], parts[-1]))
        else:
            for item in re.split(r",", group):
                item = item.strip()
                if item:
                    out.append((path.split("::")[0], item.split("::")[-1].split(" as ")[-1]))
    return out


print(f"{'crate':<22} {'pub mods':>8} {'root re-exports':>15} {'public items':>12} {'two paths':>9}")
for crate in sorted(os.listdir(os.path.join(root, "crates"))):
    src = os.path.join(root, "crates", crate, "src")
    lib = os.path.join(src, "lib.rs")
    if not os.path.isfile(lib):
        continue
    code = strip_comments(open(lib).read())
    public = re.findall(r"^pub mod (\w+);", code, re.M)
    uses = reexports(code)
    # A front crate's `pub use gridnav_x::*;`: every root name of that crate.
    for glob in re.findall(r"^pub use (gridnav_\w+)::\*;", code, re.M):
        other = os.path.join(root, "crates", glob[len("gridnav_"):], "src", "lib.rs")
        if os.path.isfile(other):
            uses += [(glob, name) for _, name in reexports(strip_comments(open(other).read()))]
    items = set()
    for m in ITEM.finditer(code):
        if not m.group(0).startswith("pub mod"):
            items.add(("", m.group(1)))
    for module in public:
        for path in (os.path.join(src, module + ".rs"), os.path.join(src, module, "mod.rs")):
            if os.path.isfile(path):
                for m in ITEM.finditer(strip_comments(open(path).read())):
                    if not m.group(0).startswith("pub mod"):
                        items.add((module, m.group(1)))
    reexported = {name for _, name in uses}
    two = sum(1 for module, name in items if module in public and name in reexported)
    print(f"gridnav-{crate:<14} {len(public):>8} {len(uses):>15} {len(items) + len([u for u in uses if u[0] not in public]):>12} {two:>9}")
