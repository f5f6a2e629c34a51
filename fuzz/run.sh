#!/usr/bin/env bash
# Fuzz every target for SECONDS each (default 300), one after another on one
# core, then minimise each corpus back into fuzz/corpus/TARGET (libFuzzer's
# -merge=1: the smallest set of inputs with the same coverage). Crashes are
# written to fuzz/artifacts/TARGET/; copy each into fuzz/regressions/TARGET/
# with a test once fixed. Needs cargo-fuzz (`cargo install cargo-fuzz`); on a
# stable toolchain, RUSTC_BOOTSTRAP=1 lets it pass libFuzzer's -Z flags.
#
#   bash fuzz/run.sh [SECONDS] [TARGET...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-300}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(map config rules checkpoint qtable image folder sweep)
fi
export RUSTC_BOOTSTRAP=1
cargo fuzz build -O -a --sanitizer none
bin=fuzz/target/x86_64-unknown-linux-gnu/release
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for t in "${targets[@]}"; do
    mkdir -p "$work/$t" "$work/min-$t" "fuzz/artifacts/$t" "fuzz/corpus/$t"
    echo "== $t: ${seconds}s, corpus of $(ls "fuzz/corpus/$t" | wc -l) inputs"
    status=0
    "$bin/$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
        -print_final_stats=1 -artifact_prefix="fuzz/artifacts/$t/" \
        "$work/$t" "fuzz/corpus/$t" 2>&1 | tee "$work/$t.log" |
        grep -E "^#[0-9]+ +(INITED|DONE)|^stat::|ERROR|panicked|SUMMARY" || status=$?
    "$bin/$t" -merge=1 "$work/min-$t" "fuzz/corpus/$t" "$work/$t" >"$work/$t.merge.log" 2>&1
    rm -rf "fuzz/corpus/$t"
    mv "$work/min-$t" "fuzz/corpus/$t"
    echo "== $t: corpus now $(ls "fuzz/corpus/$t" | wc -l) inputs, $(cat "fuzz/corpus/$t"/* | wc -c) bytes; crashes: $(ls "fuzz/artifacts/$t" | wc -l)"
done
