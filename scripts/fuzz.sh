#!/usr/bin/env bash
# Runs the cargo-fuzz targets of fuzz/ for SECONDS each (default 60), one after the other, at
# the lowest priority. Needs cargo-fuzz (`cargo install cargo-fuzz`) and a nightly toolchain
# (`rustup toolchain install nightly`); without nightly, FUZZ_TOOLCHAIN=stable uses the
# stable compiler with RUSTC_BOOTSTRAP=1 (unsupported by the Rust project, but it builds the
# sanitizer instrumentation the same way).
#
#   scripts/fuzz.sh [SECONDS] [TARGET...]    targets: tessellation decode_study c_api
#
# Each target's corpus is fuzz/corpus/<target>/ (seeded from tests/data and the saved
# regressions); a crash is written to fuzz/artifacts/<target>/ and copied into
# tests/data/fuzz_regressions/<target>/, which tests/fuzz_regressions.rs replays on stable.
# The summary (executions, coverage, findings) of each run goes to fuzz/logs/<target>.log.
set -euo pipefail
cd "$(dirname "$0")/../fuzz"
secs="${1:-60}"
shift || true
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(tessellation decode_study c_api)
toolchain="${FUZZ_TOOLCHAIN:-nightly}"
if [ "$toolchain" = stable ]; then
  export RUSTC_BOOTSTRAP=1
fi
mkdir -p logs
for t in "${targets[@]}"; do
  mkdir -p "corpus/$t" "artifacts/$t" "../tests/data/fuzz_regressions/$t"
  cp -n ../tests/data/fuzz_regressions/"$t"/* "corpus/$t/" 2>/dev/null || true
  if [ "$t" = decode_study ]; then
    for f in ../tests/data/*.png ../tests/data/*.jpg ../tests/data/*.pgm; do
      [ -f "$f" ] && [ "$(stat -c %s "$f")" -lt 200000 ] && cp -n "$f" "corpus/$t/" || true
    done
  fi
  echo "== $t: $secs s" | tee "logs/$t.log"
  status=0
  nice -n 19 cargo "+$toolchain" fuzz run --release "$t" "corpus/$t" -- \
    -max_total_time="$secs" -rss_limit_mb=4096 -timeout=30 -print_final_stats=1 \
    -artifact_prefix="artifacts/$t/" 2>&1 | tee -a "logs/$t.log" | grep -E "^#[0-9]+.*(DONE|pulse)|ERROR|SUMMARY|stat::" || status=$?
  for a in artifacts/"$t"/*; do
    [ -f "$a" ] && cp -n "$a" "../tests/data/fuzz_regressions/$t/" && echo "finding saved: $a"
  done
  grep -E "^#[0-9]+.*DONE|stat::number_of_executed_units|cov:" "logs/$t.log" | tail -3 || true
done
