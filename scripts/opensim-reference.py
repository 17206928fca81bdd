#!/usr/bin/env python3
"""Reference data from OpenSim itself for cpg-walk's `.osim` engine (issue 30).

Writes, under OUT (default tests/data/opensim-reference/):
  curves.csv   each Millard2012 curve of H0918v3.osim's first muscle, sampled over its domain
               (OpenSim's SmoothSegmentedFunction via the curve objects' calcValue);
  contact.csv  the right foot's HuntCrossleyForce on calcn_r against penetration, slip and
               approach speed (Simbody's HuntCrossleyForce through OpenSim's force record);
  limits.csv   the knee CoordinateLimitForce against angle and speed;
  mtu.csv      Millard2012EquilibriumMuscle at prescribed pose (MTU length), fibre length and
               activation: OpenSim's fibre velocity (its damped equilibrium solve) and tendon
               force, for three muscles;
  openloop.csv 0.5 s of the whole model, open loop, from the initial state of cpg-walk's replay
               of H0918GaitRS2Osim4.par (openloop-input.sto, written by cpg-walk) with that
               replay's excitations held over each 5 ms control step; SCONE's ModelOpenSim4
               integrator settings (SemiExplicitEuler2, accuracy 0.001, max step = control step);
               openloop-1e-5.csv the same at accuracy 1e-5;
  init.csv     the start-up layer at that initial state: OpenSim's equilibrateMuscles fibre
               lengths at cpg-walk's activations, and SCONE's initial_load fit of pelvis_ty
               (ModelOpenSim4::FixTkState) with OpenSim's contact force.
Every file starts with `# opensim <version>` so that a reference states what made it.

Usage: python3 scripts/opensim-reference.py [OUT [INPUT.sto SECONDS]]   (needs `pip install
opensim`, 4.6). INPUT.sto and SECONDS replace the open loop's input and length (diagnostics:
`cpg-walk replay … --sto RUN.sto --sto-interval 0`); the committed reference uses the defaults.
openloop-input.sto is written by (from models/opensim, with the engine under test):
  cpg-walk replay init/H0918GaitRS2Osim4.par --scenario "Gait2D - H0918 - OpenSim4.scone" \
    --sto ../../tests/data/opensim-reference/openloop-input.sto --sto-interval 0 \
    CmaOptimizer.SimulationObjective.max_duration=0.5
"""
import math
import os
import sys

import opensim as osim

from opensim_common import OpenLoop, read_sto, set_state

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODEL = os.path.join(ROOT, "models", "opensim", "models", "H0918v3.osim")
OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "tests", "data", "opensim-reference")


def header():
    return "# opensim %s\n" % osim.GetVersion()


def g(v):
    return repr(float(v))


def curves(model):
    mus = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(0))
    rows = []
    spans = {
        "active_force_length": (mus.getActiveForceLengthCurve(), 0.3, 2.0),
        "force_velocity": (mus.getForceVelocityCurve(), -1.2, 1.2),
        "fiber_force_length": (mus.getFiberForceLengthCurve(), 0.9, 1.8),
        "tendon_force_length": (mus.getTendonForceLengthCurve(), 0.99, 1.06),
    }
    n = 401
    for name, (c, lo, hi) in spans.items():
        for i in range(n):
            x = lo + (hi - lo) * i / (n - 1)
            rows.append("%s,%s,%s" % (name, g(x), g(c.calcValue(x))))
    with open(os.path.join(OUT, "curves.csv"), "w") as f:
        f.write(header())
        f.write("# muscle %s of H0918v3.osim\ncurve,x,y\n" % mus.getName())
        f.write("\n".join(rows) + "\n")


def contact(model, state):
    # Zero joint angles: both calcn spheres' lowest points sit 0.94905 m below pelvis_ty.
    coords = model.getCoordinateSet()
    hc = model.getForceSet().get("foot_r")
    labels = list(hc.getRecordLabels().get(i) for i in range(hc.getRecordLabels().getSize()))
    ix = labels.index("foot_r.calcn_r.force.X")
    iy = labels.index("foot_r.calcn_r.force.Y")
    rows = []
    for depth in (1e-6, 1e-5, 5e-5, 1e-4, 2e-4, 5e-4):
        for slip in (0.0, 0.01, 0.05, 0.15, 0.5):
            for approach in (0.0, 0.1):
                for i in range(coords.getSize()):
                    coords.get(i).setValue(state, 0.0, False)
                    coords.get(i).setSpeedValue(state, 0.0)
                coords.get("pelvis_ty").setValue(state, 0.94905 - depth, False)
                coords.get("pelvis_tx").setSpeedValue(state, slip)
                coords.get("pelvis_ty").setSpeedValue(state, -approach)
                model.realizeDynamics(state)
                v = hc.getRecordValues(state)
                rows.append(",".join(g(x) for x in (depth, slip, approach, v.get(ix), v.get(iy))))
    with open(os.path.join(OUT, "contact.csv"), "w") as f:
        f.write(header())
        f.write("# HuntCrossleyForce foot_r on calcn_r; zero joint angles, pelvis_ty = 0.94905 - depth\n")
        f.write("depth,slip,approach,fx,fy\n")
        f.write("\n".join(rows) + "\n")


def limits(model, state):
    clf = osim.CoordinateLimitForce.safeDownCast(model.getForceSet().get("KneeLimit_r"))
    coords = model.getCoordinateSet()
    knee = coords.get("knee_angle_r")
    rows = []
    for deg in (-125.0, -120.005, -119.0, -60.0, -5.01, -5.005, -4.995, -4.0, 0.0, 10.0):
        for speed in (0.0, 1.0, -2.0):
            knee.setValue(state, math.radians(deg), False)
            knee.setSpeedValue(state, speed)
            model.realizeDynamics(state)
            rows.append(",".join(g(x) for x in (math.radians(deg), speed, clf.calcLimitForce(state))))
    with open(os.path.join(OUT, "limits.csv"), "w") as f:
        f.write(header())
        f.write("# CoordinateLimitForce KneeLimit_r\nq,qdot,tau\n")
        f.write("\n".join(rows) + "\n")


def mtu(model, state):
    coords = model.getCoordinateSet()
    rows = []
    for name, coord in (("hamstrings_r", "knee_angle_r"), ("vasti_r", "knee_angle_r"), ("soleus_r", "ankle_angle_r")):
        mus = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(name))
        lopt = mus.getOptimalFiberLength()
        for deg in (-60.0, -20.0, 0.0, 10.0):
            for norm in (0.5, 0.8, 1.0, 1.2):
                for a in (0.01, 0.3, 1.0):
                    for i in range(coords.getSize()):
                        coords.get(i).setValue(state, 0.0, False)
                        coords.get(i).setSpeedValue(state, 0.0)
                    coords.get("pelvis_ty").setValue(state, 2.0, False)
                    coords.get(coord).setValue(state, math.radians(deg), False)
                    mus.setActivation(state, a)
                    mus.setFiberLength(state, norm * lopt)
                    model.realizeDynamics(state)
                    rows.append(",".join([name] + [g(x) for x in (
                        mus.getLength(state), norm * lopt, a,
                        mus.getFiberVelocity(state), mus.getTendonForce(state),
                        mus.getMaxIsometricForce())]))
    with open(os.path.join(OUT, "mtu.csv"), "w") as f:
        f.write(header())
        f.write("# Millard2012EquilibriumMuscle at prescribed MTU length, fibre length and activation\n")
        f.write("muscle,l_mtu,l_fiber,activation,fiber_velocity,tendon_force,f_max\n")
        f.write("\n".join(rows) + "\n")


INPUT = sys.argv[2] if len(sys.argv) > 3 else os.path.join(ROOT, "tests", "data", "opensim-reference", "openloop-input.sto")
STATE_FILE = os.path.join(ROOT, "models", "opensim", "init", "InitStateH0918Gait10ActA.zml")
CONTROL_STEP = 0.005  # the scenario's fixed_control_step_size
DURATION = float(sys.argv[3]) if len(sys.argv) > 3 else 0.5


def total_contact_force(model, state):
    """SCONE's Model::GetTotalContactForce: the sum over legs of |leg contact force| [N]; a
    leg's force is its HuntCrossleyForce's record on the ground (the reaction, same norm)."""
    model.realizeDynamics(state)
    total = 0.0
    forces = model.getForceSet()
    for i in range(forces.getSize()):
        hc = osim.HuntCrossleyForce.safeDownCast(forces.get(i))
        if hc is None:
            continue
        labels = hc.getRecordLabels()
        values = hc.getRecordValues(state)
        f = [values.get(j) for j in range(labels.getSize()) if ".ground.force." in labels.get(j)]
        total += math.sqrt(sum(x * x for x in f))
    return total


def fix_load(model, state, load):
    """SCONE's ModelOpenSim4::FixTkState(load·BW, 0.1) on pelvis_ty (scone-core ModelOpenSim4.cpp)."""
    ty = model.getCoordinateSet().get("pelvis_ty")
    bw = -model.getGravity().get(1) * model.getTotalMass(state)
    target = load * bw
    init = ty.getValue(state)
    top = init
    while total_contact_force(model, state) > target and top - init < 10.0:
        top += 0.1
        ty.setValue(state, top, False)
    bottom = top
    while True:
        bottom -= 0.1
        ty.setValue(state, bottom, False)
        if not (total_contact_force(model, state) <= target and bottom - init > -10.0):
            break
    for _ in range(100):
        new_ty = (top + bottom) / 2
        ty.setValue(state, new_ty, False)
        force = total_contact_force(model, state)
        if abs(force - target) / target <= 0.1:
            break
        if force > target:
            bottom = new_ty
        else:
            top = new_ty
    return init, new_ty, force, target


def state_file_value(key):
    """A `values { key = … }` entry of SCONE's state file."""
    with open(STATE_FILE) as f:
        for line in f:
            p = line.split("=")
            if len(p) == 2 and p[0].strip() == key:
                return float(p[1])
    raise KeyError(key)


def init_layer(model, labels, row0):
    state = model.initSystem()
    set_state(model, state, labels, row0)
    col = {l: i for i, l in enumerate(labels)}
    rows = []
    # SCONE fits from the state file's pelvis_ty (its offset is excluded) with OpenSim's contact.
    model.getCoordinateSet().get("pelvis_ty").setValue(state, state_file_value("pelvis_ty"), False)
    init, ty, force, target = fix_load(model, state, 1.0)
    rows.append("initial_load,pelvis_ty,%s,%s" % (g(row0[col["pelvis_ty"]]), g(ty)))
    # the load fit's goal (load·BW) and OpenSim's contact force at OpenSim's fitted height
    rows.append("initial_load,target_and_contact_force,%s,%s" % (g(target), g(force)))
    # equilibrateMuscles at cpg-walk's pose, speeds and activations
    set_state(model, state, labels, row0)
    model.equilibrateMuscles(state)
    for i in range(model.getMuscles().getSize()):
        mus = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(i))
        rows.append("fiber_length,%s,%s,%s" % (
            mus.getName(), g(row0[col[mus.getName() + ".fiber_length"]]), g(mus.getFiberLength(state))))
    with open(os.path.join(OUT, "init.csv"), "w") as f:
        f.write(header())
        f.write("# start-up at openloop-input.sto's t = 0: cpg-walk's value, then OpenSim's\n")
        f.write("quantity,name,cpg_walk,opensim\n")
        f.write("\n".join(rows) + "\n")


def openloop(labels, rows, accuracy, out_name):
    """OpenSim from cpg-walk's t = 0 state with its excitations, zero-order hold per step,
    SemiExplicitEuler2 at `accuracy`, into OUT/out_name; the controls set between steps as
    SCONE sets them (opensim_common.OpenLoop)."""
    times = [r[0] for r in rows]
    steps = int(round(DURATION / CONTROL_STEP))
    assert len(rows) > steps and abs(times[steps] - DURATION) < 1e-9, "input too short"
    run = OpenLoop(MODEL, labels, rows)
    model, state = run.model, run.state
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    manager = run.manager(state, accuracy, CONTROL_STEP)
    out = []

    def record(s, t):
        model.realizeVelocity(s)
        out.append(",".join([g(t)] + [g(coords.get(i).getValue(s)) for i in range(len(names))]
                            + [g(coords.get(i).getSpeedValue(s)) for i in range(len(names))]))

    record(state, 0.0)
    for k in range(1, steps + 1):
        run.set_controls(k)
        s = manager.integrate(times[k])
        model.realizeAcceleration(s)
        record(s, times[k])
    with open(os.path.join(OUT, out_name), "w") as f:
        f.write(header())
        f.write("# H0918v3.osim open loop from openloop-input.sto (cpg-walk replay of H0918GaitRS2Osim4.par);"
                " SemiExplicitEuler2, accuracy %s, max step %s s; controls set between steps as SCONE\n"
                % (g(accuracy), g(CONTROL_STEP)))
        f.write("t," + ",".join(names) + "," + ",".join(n + "_u" for n in names) + "\n")
        f.write("\n".join(out) + "\n")


def main():
    os.makedirs(OUT, exist_ok=True)
    osim.Logger.removeFileSink()  # no opensim.log beside the caller
    osim.Logger.setLevelString("error")
    model = osim.Model(MODEL)
    state = model.initSystem()
    curves(model)
    contact(model, state)
    limits(model, state)
    mtu(model, state)
    labels, rows = read_sto(INPUT)
    init_layer(model, labels, rows[0])
    # SCONE's accuracy, and a tight one that checks the integrator's algorithm itself
    openloop(labels, rows, 0.001, "openloop.csv")
    openloop(labels, rows, 1e-5, "openloop-1e-5.csv")


if __name__ == "__main__":
    main()
