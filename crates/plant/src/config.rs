//! Hyfydy force/integrator settings from a scenario (`ModelHyfydy { … }`) or an
//! `HfdConfig*.zml` (scone-semantics.md §7.2): friction law, muscle model, activation dynamics.

use crate::load::LoadError;
use crate::model::{Friction, Model};
use muscle::{ActivationModel, MuscleModel};
use zml::Node;

impl Model {
    /// Applies the settings found anywhere under `node`:
    /// - `contact_force_hunt_crossley { viscosity }` → regularized Coulomb (η default 1e3 N·s/m);
    /// - `contact_force_hunt_crossley_sb { transition_velocity }` → Hollars (v_tr default 0.1 m/s);
    /// - `muscle_force_m2012fast { xi }` (β default 0.1) or `muscle_force_gh2010 {}`;
    /// - `activation_rate` / `deactivation_rate` [1/s] in `muscle_activation` or an integrator
    ///   block → every muscle;
    /// - `use_opensim_activation_dynamics = 0|1`.
    ///
    /// Other keys (`planar_joint_force_pnld`, `simple_collision_detection`, integrator
    /// accuracy, …) need nothing here and are ignored. Bad values are errors naming file and line.
    pub fn apply_hfd_config(&mut self, node: &Node) -> Result<(), LoadError> {
        for c in &node.children {
            match c.key.as_str() {
                "contact_force_hunt_crossley" => {
                    let viscosity = c.opt_f64("viscosity")?.unwrap_or(1e3);
                    if viscosity <= 0.0 {
                        return Err(c.req("viscosity")?.error("must be > 0"));
                    }
                    self.settings.friction = Friction::RegularizedCoulomb { viscosity };
                }
                "contact_force_hunt_crossley_sb" => {
                    let transition_velocity = c.opt_f64("transition_velocity")?.unwrap_or(0.1);
                    if transition_velocity <= 0.0 {
                        return Err(c.req("transition_velocity")?.error("must be > 0"));
                    }
                    self.settings.friction = Friction::Hollars {
                        transition_velocity,
                        viscous: 0.0,
                    };
                }
                "muscle_force_m2012fast" => {
                    let xi = c.opt_f64("xi")?.unwrap_or(0.1);
                    if xi <= 0.0 {
                        return Err(c.req("xi")?.error("must be > 0"));
                    }
                    self.muscle_config.model = MuscleModel::M2012Fast { xi };
                }
                "muscle_force_gh2010" => self.muscle_config.model = MuscleModel::GH2010,
                "use_opensim_activation_dynamics" => {
                    self.muscle_config.activation = if c.as_bool()? {
                        ActivationModel::OpenSim
                    } else {
                        ActivationModel::Hyfydy
                    };
                }
                "activation_rate" | "deactivation_rate" => {
                    let r = c.as_f64()?;
                    if r <= 0.0 {
                        return Err(c.error("must be > 0"));
                    }
                    for p in &mut self.muscles {
                        if c.key == "activation_rate" {
                            p.activation_rate = r;
                        } else {
                            p.deactivation_rate = r;
                        }
                    }
                }
                _ => {}
            }
            if !c.children.is_empty() {
                self.apply_hfd_config(c)?;
            }
        }
        for p in &self.muscles {
            p.validate().map_err(|e| node.error(e))?;
        }
        Ok(())
    }
}
