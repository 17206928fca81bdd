#!/bin/sh
# Speed side by side (issue 30): cpg-walk's .osim engine against OpenSim 4.6 on H0918v3.osim,
# one run, back to back: the same t = 0 state and the same open-loop excitations (0.5 s of
# tests/data/opensim-reference/openloop-input.sto, cpg-walk's replay of SCONE's
# H0918GaitRS2Osim4.par), SCONE ModelOpenSim4's integrator settings (SemiExplicitEuler2,
# accuracy 0.001, max step = the 5 ms control step). Prints each engine's JSON line, then the
# ratio and its decomposition:
#   ratio = (OpenSim's attempts / ours) × (OpenSim's cost per attempt / ours)
# on-CPU time of each engine's thread (the fastest of REPEATS runs; waits for a shared core not
# counted), wall time beside it.
# Needs OpenSim for Python: OPENSIM_PYTHON=/path/to/venv/bin/python (default python3).
# Usage: scripts/opensim-speed.sh [REPEATS [ACCURACY]]
set -e
cd "$(dirname "$0")/.."
R=${1:-5}; A=${2:-0.001}
PY=${OPENSIM_PYTHON:-python3}
cargo build -q -p plant --release --example osim_speed
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
OURS=$(target/release/examples/osim_speed "$R" "$A")
THEIRS=$("$PY" scripts/opensim-speed.py "$R" "$A")
echo "$OURS"
echo "$THEIRS"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
"$PY" - "$OURS" "$THEIRS" <<'EOF'
import json, sys
c, o = json.loads(sys.argv[1]), json.loads(sys.argv[2])
def per_s(r, k):
    return r[k] / r["simulated_s"]
print("per simulated second: cpg-walk %.1f ms on-CPU (%.1f ms wall), OpenSim %.1f ms on-CPU (%.1f ms wall)"
      % (1e3 * per_s(c, "cpu_s"), 1e3 * per_s(c, "wall_s"), 1e3 * per_s(o, "cpu_s"), 1e3 * per_s(o, "wall_s")))
print("steps taken: cpg-walk %d, OpenSim %d; attempted: %d, %d; evaluations (Simbody: realizations): %d, %d"
      % (c["steps_taken"], o["steps_taken"], c["steps_attempted"], o["steps_attempted"],
         c["evaluations"], o["realizations"]))
steps = o["steps_attempted"] / c["steps_attempted"]
cost_c = c["cpu_s"] / c["steps_attempted"]
cost_o = o["cpu_s"] / o["steps_attempted"]
print("cost per attempted step: cpg-walk %.2f µs, OpenSim %.1f µs; per evaluation: %.2f µs, %.1f µs"
      % (1e6 * cost_c, 1e6 * cost_o, 1e6 * c["cpu_s"] / c["evaluations"], 1e6 * o["cpu_s"] / o["realizations"]))
print("ratio (on-CPU) %.1fx = steps %.3f x cost per step %.1f; wall-time ratio %.1fx"
      % (o["cpu_s"] / c["cpu_s"], steps, cost_o / cost_c, o["wall_s"] / c["wall_s"]))
print("200x would need %.2f µs per attempted step at OpenSim's step count (%.2f µs per evaluation)"
      % (1e6 * o["cpu_s"] / 200 / o["steps_attempted"], 1e6 * o["cpu_s"] / 200 / o["realizations"]))
EOF
