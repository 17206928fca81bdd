#!/usr/bin/env bash
# Optimization throughput of two builds side by side (issue 15): each runs 20 generations
# (λ = 10, 200 evaluations) of the bundled Geyer–Herr scenario from its own checkout's
# committed walking gait, 1 and 2 threads, the builds interleaved for ROUNDS rounds.
#   scripts/throughput-side-by-side.sh OLD_BIN OLD_CHECKOUT NEW_BIN NEW_CHECKOUT [ROUNDS]
# e.g. with a worktree of the baseline commit built into its own target folder:
#   git worktree add /tmp/base ff12fd5 && (cd /tmp/base && cargo build --release -p cpg-walk)
#   scripts/throughput-side-by-side.sh /tmp/base/target/release/cpg-walk /tmp/base \
#       target/release/cpg-walk . 2
# (`cpg-walk bench --throughput-generations 20` measures the same for one build, with the
# parallel efficiency and its causes.)
usage_lines=11 default_rounds=2
. "$(dirname "$0")/side-by-side-args.sh"
run() { # label bin checkout threads
    rm -rf "$tmp/run"
    local t0 t1 ev
    t0=$(date +%s%N)
    (cd "$3" && "$2" optimize models/gh2010-h0918v3.scone --init models/gh2010-h0918v3.par \
        --max-generations 20 --threads "$4" --out "$tmp/run" >/dev/null 2>"$tmp/err") \
        || { cat "$tmp/err" >&2; exit 1; }
    t1=$(date +%s%N)
    ev=$(tail -1 "$tmp/run/history.txt" | cut -f8)
    awk -v l="$1" -v t="$4" -v e="$ev" -v ns=$((t1 - t0)) 'BEGIN { printf "%s threads=%s evaluations=%d wall_s=%.3f evaluations_per_s=%.1f\n", l, t, e, ns / 1e9, e / (ns / 1e9) }'
}
for _ in $(seq "$rounds"); do
    for t in 1 2; do
        run old "$old_bin" "$old_dir" "$t"
        run new "$new_bin" "$new_dir" "$t"
    done
done
