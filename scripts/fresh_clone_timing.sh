#!/usr/bin/env bash
# What a newcomer meets: the README's two commands on a fresh clone of this checkout, timed
# (BENCHMARKS.md, "The build"). Run it with nothing else on the machine; crates come from
# cargo's download cache (offline), so the network is not timed.
# Usage: scripts/fresh_clone_timing.sh [DIR]   (default: a new temporary folder; removed after)
set -uo pipefail
src=$(cd "$(dirname "$0")/.." && pwd)
dir=${1:-$(mktemp -d)}
rm -rf "$dir" && git clone -q "$src" "$dir" && cd "$dir" || exit 1
export CARGO_NET_OFFLINE=true
t0=$(date +%s.%N)
cargo xtask eval --episodes 100 > eval.out 2> eval.err || { echo "eval failed: $dir/eval.err"; exit 1; }
t1=$(date +%s.%N)
cargo test --release > test.out 2>&1 || { echo "tests failed: $dir/test.out"; exit 1; }
t2=$(date +%s.%N)
python3 -c "print('eval (build + run): %.1f s; tests (build + run): %.1f s; both: %.1f s' % ($t1 - $t0, $t2 - $t1, $t2 - $t0))"
grep -E "^eval:" eval.out
grep -E "Finished" eval.err | tail -1 | sed 's/^ */build: /'
grep -E "Finished" test.out | head -1 | sed 's/^ */test build: /'
grep "test result" test.out | awk '{p += $4; f += $6} END {print p " tests passed, " f " failed"}'
if [ -z "${1:-}" ]; then rm -rf "$dir"; fi
