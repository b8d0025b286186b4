#!/usr/bin/env bash
# Bounded fuzzing: builds the targets once, then runs each named target (default: every target
# of fuzz/Cargo.toml) for FUZZ_SECONDS (default 40) seconds from its seeds in fuzz/seeds/TARGET.
# A crash, a panic, a timeout (FUZZ_TIMEOUT_S per input, default 10) or an allocation above
# FUZZ_RSS_MB (default 2048) fails the run; the input is kept under $FUZZ_WORK/artifacts.
# The seed directories are only read: new corpus entries go to $FUZZ_WORK (a temporary
# directory unless set), so the checkout stays clean.
#
#   fuzz/run.sh                          # every target, 40 s each
#   FUZZ_SECONDS=300 fuzz/run.sh stl     # one target for 5 minutes
set -euo pipefail
cd "$(dirname "$0")"
# cargo-fuzz needs nightly flags (-Z sanitizer); the stable toolchain accepts them with this.
export RUSTC_BOOTSTRAP=1
seconds=${FUZZ_SECONDS:-40}
timeout_s=${FUZZ_TIMEOUT_S:-10}
rss_mb=${FUZZ_RSS_MB:-2048}
work=${FUZZ_WORK:-$(mktemp -d -t coflyers-fuzz.XXXXXX)}
command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --version 0.13.2 --locked
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    mapfile -t targets < <(cargo fuzz list)
fi
# One build of every target (optimised, with debug assertions and AddressSanitizer).
cargo fuzz build
failed=()
for t in "${targets[@]}"; do
    mkdir -p "$work/corpus/$t" "$work/artifacts/$t"
    log="$work/$t.log"
    echo "fuzz $t: ${seconds} s"
    if cargo fuzz run "$t" "$work/corpus/$t" "seeds/$t" -- \
        -max_total_time="$seconds" -timeout="$timeout_s" -rss_limit_mb="$rss_mb" \
        -malloc_limit_mb="$rss_mb" -artifact_prefix="$work/artifacts/$t/" \
        -print_final_stats=1 >"$log" 2>&1; then
        execs=$(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}')
        echo "fuzz $t: ok, ${execs:-?} executions"
    else
        echo "fuzz $t: FAILED (log $log, input in $work/artifacts/$t/)" >&2
        grep -E 'ERROR|panicked|SUMMARY|Test unit written' "$log" | head -20 >&2 || true
        failed+=("$t")
    fi
done
if [ ${#failed[@]} -gt 0 ]; then
    echo "fuzzing failed: ${failed[*]}" >&2
    exit 1
fi
