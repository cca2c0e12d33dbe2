//! Which readings of the paper (docs/paper-notes.md) a configuration flies: every reported
//! number carries this string.

use skyloop_types::{AlphaTerm, Config, PositionForm};

pub fn reading(cfg: &Config) -> String {
    let p = &cfg.controllers.iibsmc.position;
    let law = match p.law {
        PositionForm::Printed => "eq25-27 printed",
        PositionForm::Corrected => "eq25-27 corrected",
    };
    let alpha = match cfg.controllers.iibsmc.attitude.alpha_term {
        AlphaTerm::WithInertia => "eq47 alpha*J",
        AlphaTerm::Printed => "eq47 alpha printed",
    };
    let e = &cfg.scenario.model_error;
    format!(
        "{law}; {alpha}; tanh width {}; model error m*{} J*{} from {} s; wind W20 {} kt, mean {:?} m/s from {} s",
        p.boundary_layer,
        e.mass_factor,
        e.inertia_factor,
        e.at_s,
        cfg.wind.w20_kt,
        cfg.wind.mean_mps,
        cfg.wind.on_at_s
    )
}
