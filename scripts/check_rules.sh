#!/usr/bin/env bash
# The rules of docs/design.md ("Rules that are checked") that a script can check, as CI runs
# them: no circle of module files inside a crate, no unused dependency, sizes within their
# marks, and no machine path in any tracked file (a path of the machine a file was written on means nothing on a
# reader's). Exit status 1 on the first rule broken.
set -euo pipefail
cd "$(dirname "$0")/.."

python3 scripts/module_cycles.py
python3 scripts/layering.py
python3 scripts/unused_deps.py
# Sizes: the command line stays thin (xtask/src under 1,600 lines: its logic lives in the
# libraries; 1,600 since `rl` made seventeen subcommands), no library source file over 750 lines, no function over 130 lines.
xtask_lines=$(cat xtask/src/*.rs | wc -l)
if [ "$xtask_lines" -ge 1600 ]; then
    echo "xtask/src is $xtask_lines lines, the mark is under 1,600: move logic into a library"
    exit 1
fi
big=$(find crates -path '*/src/*' -name '*.rs' -exec wc -l {} + | awk '$2 != "total" && $1 > 750')
if [ -n "$big" ]; then
    echo "library source files over 750 lines: $big"
    exit 1
fi
long=$(python3 scripts/longest_functions.py 1 | awk '$1 > 130')
if [ -n "$long" ]; then
    echo "a function over 130 lines: $long"
    exit 1
fi
echo "sizes within their marks (xtask/src $xtask_lines lines)"
# The pattern is split so that this file does not match itself.
machine='/(wo''rk|tm''p|ho''me|ro''ot)/'
if git grep -nE "$machine" -- . ; then
    echo "machine paths in tracked files (above): name the file relative to the repository, or a placeholder"
    exit 1
fi
echo "no machine paths"
