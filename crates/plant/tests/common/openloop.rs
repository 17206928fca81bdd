//! The open loop of `tests/data/opensim-reference/openloop-input.sto` (issue 30), shared by
//! the conformance test `osim_reference` and the speed example `osim_speed`.
use plant::{Model, State};
use std::path::Path;

/// A `.sto`'s labels and rows (after `endheader`; the first column is time).
pub fn read_sto(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines().skip_while(|l| *l != "endheader").skip(1);
    let labels: Vec<String> = lines
        .next()
        .unwrap()
        .split('\t')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split('\t').map(|x| x.parse().unwrap()).collect())
        .collect();
    (labels, rows)
}

/// The state of `row` by `labels`: coordinates `<dof>`, speeds `<dof>_u`, and each muscle's
/// `<name>.activation` and `<name>.fiber_length`.
pub fn start_state(m: &Model, labels: &[String], row: &[f64]) -> State {
    let col = |name: &str| labels.iter().position(|l| l == name).unwrap();
    let mut s = State::zeros();
    for (i, d) in m.dofs.iter().enumerate() {
        s.q[i] = row[col(&d.name)];
        s.qd[i] = row[col(&format!("{}_u", d.name))];
    }
    for (i, n) in m.muscle_names().iter().enumerate() {
        s.muscles[i].activation = row[col(&format!("{n}.activation"))];
        s.muscles[i].fiber_length = row[col(&format!("{n}.fiber_length"))];
    }
    s
}
