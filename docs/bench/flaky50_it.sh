#!/usr/bin/env bash
# The resume test inside the one test binary, with the other sac tests beside it, 50 runs.
#   bash docs/bench/flaky50_it.sh   (from the repository root, after `cargo test --workspace --no-run`)
set -u
cd "$(dirname "$0")/../../tests"
# The workspace's `it` binary (the firmware has one of the same name): the one listing the test.
B=""
for candidate in $(ls -t ../target/debug/deps/it-* | grep -v '\.d$'); do
  if "$candidate" --list 2>/dev/null | grep -q "^sac::training::a_resumed_run_continues_exactly"; then
    B=$candidate
    break
  fi
done
[ -n "$B" ] || { echo "no built tests/it binary: run cargo test --workspace --no-run first"; exit 2; }
pass=0
for i in $(seq 1 50); do
  if $B sac:: --test-threads 2 > ${TMPDIR:-/tmp}/flaky_last.log 2>&1; then pass=$((pass+1)); else echo "run $i failed"; cp ${TMPDIR:-/tmp}/flaky_last.log ${TMPDIR:-/tmp}/flaky_fail_$i.log; fi
  grep -q "a_resumed_run_continues_exactly ... ok" ${TMPDIR:-/tmp}/flaky_last.log || echo "run $i: resume test not ok"
done
echo "passed $pass of 50"
