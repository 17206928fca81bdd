#!/usr/bin/env python3
"""OpenSim 4.6's half of scripts/opensim-speed.sh (issue 30, speed side by side).

H0918v3.osim open loop from the t = 0 state of tests/data/opensim-reference/openloop-input.sto
(cpg-walk's replay of SCONE's H0918GaitRS2Osim4.par: coordinates, speeds, activations, fibre
lengths) with that replay's excitations held over each 5 ms control step and set between
steps as SCONE sets them, as scripts/opensim-reference.py's `openloop` (the committed
conformance run; both drive it through opensim_common.OpenLoop): SemiExplicitEuler2,
accuracy 0.001, max step = the control step (SCONE ModelOpenSim4's defaults), one
Manager.integrate per control step (SCONE steps its TimeStepper to each control step).
The run is repeated REPEATS times (a fresh Manager each): the fastest run's figures, and the
shortest on-CPU time of the thread (not counting waits for a shared core).

Step counts come from Simbody's Integrator (getNumStepsTaken/Attempted, getNumRealizations),
which OpenSim's Python API does not wrap: they are called through ctypes on the pointer that
Manager.getIntegrator() returns (Itanium C++ ABI: `this` is the first argument).

Prints one JSON line. Usage: opensim-speed.py [REPEATS [ACCURACY]]"""
import ctypes
import json
import os
import sys
import time

import opensim as osim

from opensim_common import OpenLoop, read_sto

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODEL = os.path.join(ROOT, "models", "opensim", "models", "H0918v3.osim")
INPUT = os.path.join(ROOT, "tests", "data", "opensim-reference", "openloop-input.sto")
CONTROL_STEP = 0.005  # the scenario's fixed_control_step_size
repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 3
accuracy = float(sys.argv[2]) if len(sys.argv) > 2 else 0.001

_math = ctypes.CDLL(os.path.join(os.path.dirname(osim.__file__), "libSimTKmath.so"))


def counter(name):
    f = getattr(_math, name)
    f.restype = ctypes.c_int
    f.argtypes = [ctypes.c_void_p]
    return f


STEPS_TAKEN = counter("_ZNK5SimTK10Integrator16getNumStepsTakenEv")
STEPS_ATTEMPTED = counter("_ZNK5SimTK10Integrator20getNumStepsAttemptedEv")
REALIZATIONS = counter("_ZNK5SimTK10Integrator18getNumRealizationsEv")


def counts(manager):
    p = ctypes.c_void_p(int(manager.getIntegrator()))
    return STEPS_TAKEN(p), STEPS_ATTEMPTED(p), REALIZATIONS(p)


osim.Logger.removeFileSink()
osim.Logger.setLevelString("error")
labels, rows = read_sto(INPUT)
steps = len(rows) - 1
times = [r[0] for r in rows]
run = OpenLoop(MODEL, labels, rows)
model, state = run.model, run.state
coords = model.getCoordinateSet()

best, cpu = None, float("inf")
for _ in range(max(repeats, 1)):
    run.set_controls(1)  # each run starts as the first: row 1's controls at the t = 0 state
    manager = run.manager(osim.State(state), accuracy, CONTROL_STEP)
    taken = attempted = realized = 0
    last = (0, 0, 0)
    t0, c0 = time.perf_counter(), time.thread_time()
    for k in range(1, steps + 1):
        run.set_controls(k)
        manager.integrate(times[k])
        c = counts(manager)
        # a Manager re-initialising its integrator per call would restart its counters
        d = [b - a if b >= a else b for a, b in zip(last, c)]
        taken, attempted, realized = taken + d[0], attempted + d[1], realized + d[2]
        last = c
    wall = time.perf_counter() - t0
    cpu = min(cpu, time.thread_time() - c0)
    end = manager.getState().getTime()
    if best is None or wall < best["wall_s"]:
        best = {"engine": "opensim " + osim.GetVersion(), "simulated_s": end, "wall_s": wall,
                "realtime_factor": end / wall, "steps_taken": taken,
                "steps_attempted": attempted, "realizations": realized,
                "knee_angle_l_end": coords.get("knee_angle_l").getValue(manager.getState())}
best["cpu_s"] = cpu
print(json.dumps(best))
