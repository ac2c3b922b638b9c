#!/usr/bin/env bash
# Build times of the test binaries, before against after (BENCHMARKS.md, "Build times"):
#   bash docs/bench/build_times.sh BEFORE_TREE AFTER_TREE [ROUNDS]
# Each tree is a checkout (e.g. `git worktree add /work/before34 d43b152`) with its own target
# dir. First the cold build of every test binary of each tree, one after the other; then ROUNDS
# (default 3) of warm incremental rebuilds after a one-line change (a const appended to the
# crate's lib.rs) in `ckm` and in `route`, before and after interleaved. Run it on an otherwise
# idle machine; the changes are reverted at the end. Prints one line per build.
#   bash docs/bench/build_times.sh --warm-only BEFORE_TREE AFTER_TREE [ROUNDS]
# skips the cold builds: each tree is first built as it stands, so round 1 times one change.
set -u
warm_only=0
if [ "${1:-}" = "--warm-only" ]; then warm_only=1; shift; fi
before=${1:?before tree}
after=${2:?after tree}
rounds=${3:-3}
seconds() { local start end; start=$(date +%s.%N); "$@" >/dev/null 2>&1; local rc=$?; end=$(date +%s.%N); printf 'rc=%s %.1f' $rc "$(echo "$end - $start" | bc)"; }
for tree in "$before" "$after"; do
  if [ "$warm_only" = 1 ]; then
    (cd "$tree" && cargo test --workspace --no-run -q >/dev/null 2>&1)
  else
    rm -rf "$tree/target"
    echo "cold $tree $(cd "$tree" && seconds cargo test --workspace --no-run -q)"
  fi
done
n=100
for round in $(seq 1 "$rounds"); do
  for crate in ckm route; do
    for tree in "$before" "$after"; do
      n=$((n + 1))
      echo "const _BUILD_PROBE_$n: u32 = $n;" >> "$tree/host-trainer/$crate/src/lib.rs"
      echo "warm $round $crate $tree $(cd "$tree" && seconds cargo test --workspace --no-run -q)"
    done
  done
done
for tree in "$before" "$after"; do
  (cd "$tree" && git checkout -q -- host-trainer/ckm/src/lib.rs host-trainer/route/src/lib.rs)
done
