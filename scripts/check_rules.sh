#!/usr/bin/env bash
# The rules of docs/design.md ("Rules that are checked") that a script can check, as CI runs
# them: no circle of module files inside a crate, no unused dependency, and no machine path
# in any tracked file (a path of the machine a file was written on means nothing on a
# reader's). Exit status 1 on the first rule broken.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 scripts/module_cycles.py
python3 scripts/unused_deps.py
# The pattern is split so that this file does not match itself.
machine='/(wo''rk|tm''p|ho''me|ro''ot)/'
if git grep -nE "$machine" -- . ; then
    echo "machine paths in tracked files (above): name the file relative to the repository, or a placeholder"
    exit 1
fi
echo "no machine paths"
