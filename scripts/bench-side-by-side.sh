#!/usr/bin/env bash
# Plant and control-loop benchmarks of two builds side by side (issue 15): `cpg-walk bench
# --json --throughput-generations 0` from each build's own checkout (its bundled scenario and
# committed gait), the builds alternating for ROUNDS rounds; prints each round and the medians
# of `plant/constant_excitation` and `objective/gh2010-h0918v3` [µs per simulated ms].
#   scripts/bench-side-by-side.sh OLD_BIN OLD_CHECKOUT NEW_BIN NEW_CHECKOUT [ROUNDS]
# (worktree and build of a baseline: see scripts/throughput-side-by-side.sh).
usage_lines=7 default_rounds=5
. "$(dirname "$0")/side-by-side-args.sh"
# `us_per_step` of the named benchmark in `bench --json`: the first after its name (every
# build writes a benchmark's name before its `us_per_step`).
field() { awk -v RS='"name":' -v n="\"$1" 'index($0, n) == 1 { if (match($0, /"us_per_step":[0-9.e+-]+/)) { print substr($0, RSTART + 14, RLENGTH - 14); exit } }' "$2"; }
for r in $(seq "$rounds"); do
    for b in old new; do
        if [ $b = old ]; then bin=$old_bin dir=$old_dir; else bin=$new_bin dir=$new_dir; fi
        # One run per benchmark for every build (`--repeat 1` where the build has it, so that
        # neither side gets a best of several), without the optimizer's throughput run.
        (cd "$dir" && "$bin" bench --json --throughput-generations 0 --repeat 1 >"$tmp/out" 2>/dev/null) \
            || (cd "$dir" && "$bin" bench --json --throughput-generations 0 >"$tmp/out" 2>/dev/null) \
            || (cd "$dir" && "$bin" bench --json >"$tmp/out")
        p=$(field plant/constant_excitation "$tmp/out")
        o=$(field objective/ "$tmp/out")
        echo "round $r $b plant_us=$p loop_us=$o" | tee -a "$tmp/all"
    done
done
for b in old new; do
    for k in plant_us loop_us; do
        grep " $b " "$tmp/all" | grep -o "$k=[0-9.e+-]*" | cut -d= -f2 | sort -g |
            awk -v b=$b -v k=$k '{v[NR]=$1} END {m = NR % 2 ? v[(NR+1)/2] : (v[NR/2] + v[NR/2+1]) / 2; printf "median %s %s=%.3f (%d rounds, range %.3f-%.3f)\n", b, k, m, NR, v[1], v[NR]}'
    done
done
