"""What scripts/opensim-reference.py (the conformance references) and scripts/opensim-speed.py
(the speed side by side) share: the .sto input, cpg-walk's state row in OpenSim, and the
open loop driven as SCONE's ModelOpenSim4 drives it (issue 30)."""
import opensim as osim


def read_sto(path):
    """(labels, rows) of a .sto (tab separated, after `endheader`)."""
    with open(path) as f:
        lines = f.read().splitlines()
    i = lines.index("endheader")
    labels = lines[i + 1].split("\t")
    rows = [[float(x) for x in l.split("\t")] for l in lines[i + 2:] if l]
    return labels, rows


def set_state(model, state, labels, row):
    """cpg-walk's state row into OpenSim: coordinates, speeds, activations, fibre lengths."""
    col = {l: i for i, l in enumerate(labels)}
    coords = model.getCoordinateSet()
    for i in range(coords.getSize()):
        c = coords.get(i)
        c.setValue(state, row[col[c.getName()]], False)
        c.setSpeedValue(state, row[col[c.getName() + "_u"]])
    for i in range(model.getMuscles().getSize()):
        mus = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(i))
        mus.setActivation(state, row[col[mus.getName() + ".activation"]])
        mus.setFiberLength(state, row[col[mus.getName() + ".fiber_length"]])


class OpenLoop:
    """`model_path` from the input's t = 0 state, with its excitations (row k + 1 holds those
    of control step k) set between steps as SCONE's ModelOpenSim4::AdvanceSimulationTo sets
    its controls: changing them invalidates nothing, so the first stage of each step reads
    the derivatives realized with the previous step's controls (Simbody's
    AbstractIntegratorRep::stepTo realizes them only below Stage::Acceleration)."""

    def __init__(self, model_path, labels, rows):
        self.model = osim.Model(model_path)
        self.col = {l: i for i, l in enumerate(labels)}
        self.rows = rows
        muscles = self.model.getMuscles()
        self.muscles = [muscles.get(i).getName() for i in range(muscles.getSize())]
        ctrl = osim.PrescribedController()
        ctrl.setName("openloop")
        for name in self.muscles:
            ctrl.addActuator(muscles.get(name))
            ctrl.prescribeControlForActuator(name, osim.Constant(rows[1][self.col[name + ".excitation"]]))
        self.model.addController(ctrl)
        self.state = self.model.initSystem()
        set_state(self.model, self.state, labels, rows[0])
        # The model owns the controller now: its functions, fetched back from it.
        ctrl = osim.PrescribedController.safeDownCast(self.model.getControllerSet().get("openloop"))
        self.fns = [osim.Constant.safeDownCast(ctrl.upd_ControlFunctions().get(i))
                    for i in range(len(self.muscles))]

    def manager(self, state, accuracy, max_step):
        """A Manager at `state`: SemiExplicitEuler2 at `accuracy`, longest step `max_step` [s]."""
        manager = osim.Manager(self.model)
        manager.setIntegratorMethod(osim.Manager.IntegratorMethod_SemiExplicitEuler2)
        manager.setIntegratorAccuracy(accuracy)
        manager.setIntegratorMaximumStepSize(max_step)
        manager.setWriteToStorage(False)
        manager.setPerformAnalyses(False)
        manager.initialize(state)
        return manager

    def set_controls(self, k):
        """The controls of the step that ends at row k (its excitations)."""
        for i, name in enumerate(self.muscles):
            self.fns[i].setValue(self.rows[k][self.col[name + ".excitation"]])
