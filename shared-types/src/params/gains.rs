use serde::{Deserialize, Serialize};

use super::{GeometricGains, IndiGains, PidGains, QismGains, RabcGains, Validate, check};
use crate::ConfigError;

/// Which printed form of eqs 10/20/25 the position law uses (docs/paper-notes.md (b)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PositionForm {
    /// Eqs 25–27 exactly as printed (the `-ρ ė_1T` term of eq 10); the default.
    Printed,
    /// With `ė_2T = ë_1T + ρ ė_1T`: the ρ term flips sign in eqs 25 and 27.
    Corrected,
}

/// Which printed form of the α term of eq 47 the attitude law uses (docs/paper-notes.md (e)).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AlphaTerm {
    /// `α J q̃̇_v`, since ∂β_R/∂e_2R = λ_R J; the default.
    WithInertia,
    /// `α q̃̇_v` as printed (about 130× too large).
    Printed,
}

/// I&I-BSMC position gains, Table I, and the boundary layer of Remark 4.2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IiPositionGains {
    /// λ_T (I&I estimator gain), Table I: 1.2.
    pub lambda: [f64; 3],
    /// ρ (filtered-error slope), Table I: 0.1.
    pub rho: [f64; 3],
    /// γ (virtual control gain), Table I: 1.2.
    pub gamma: [f64; 3],
    /// Q_1 (switching gain), Table I: 1.6.
    pub q1: [f64; 3],
    /// Q_2 (linear sliding gain), Table I: 0.2.
    pub q2: [f64; 3],
    /// Width w of the boundary layer `tanh(s / w)`; not given by the paper (docs/paper-notes.md (f)): 0.5.
    pub boundary_layer: f64,
    /// Printed or corrected eqs 25–27.
    pub law: PositionForm,
}

impl Default for IiPositionGains {
    fn default() -> Self {
        Self {
            lambda: [1.2; 3],
            rho: [0.1; 3],
            gamma: [1.2; 3],
            q1: [1.6; 3],
            q2: [0.2; 3],
            boundary_layer: 0.5,
            law: PositionForm::Printed,
        }
    }
}

/// Quaternion I&I attitude gains, Table I (with docs/paper-notes.md (g): K_2ψ = 33 belongs to K_2R).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IiAttitudeGains {
    /// λ_R, Table I: 1.
    pub lambda: [f64; 3],
    /// α (ω_r = -α q̃_v), Table I: 0.5.
    pub alpha: f64,
    /// K_1R, Table I: 6.
    pub k1: f64,
    /// K_2R, Table I: diag(45, 45, 33).
    pub k2: [f64; 3],
    /// Form of the α term of eq 47.
    pub alpha_term: AlphaTerm,
}

impl Default for IiAttitudeGains {
    fn default() -> Self {
        Self {
            lambda: [1.0; 3],
            alpha: 0.5,
            k1: 6.0,
            k2: [45.0, 45.0, 33.0],
            alpha_term: AlphaTerm::WithInertia,
        }
    }
}

/// The paper's controller: position and attitude.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IiBsmcGains {
    pub position: IiPositionGains,
    pub attitude: IiAttitudeGains,
}

/// Gains of every controller.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Controllers {
    pub iibsmc: IiBsmcGains,
    pub pid: PidGains,
    pub qism: QismGains,
    pub rabc: RabcGains,
    pub geometric: GeometricGains,
    pub indi: IndiGains,
}

impl Validate for IiBsmcGains {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let p = &self.position;
        let pp = format!("{path}.position");
        check::all_positive(&pp, "lambda", &p.lambda)?;
        check::all_positive(&pp, "rho", &p.rho)?;
        check::all_positive(&pp, "gamma", &p.gamma)?;
        check::all_non_negative(&pp, "q1", &p.q1)?;
        check::all_non_negative(&pp, "q2", &p.q2)?;
        check::positive(&pp, "boundary_layer", p.boundary_layer)?;
        let a = &self.attitude;
        let ap = format!("{path}.attitude");
        check::all_positive(&ap, "lambda", &a.lambda)?;
        check::positive(&ap, "alpha", a.alpha)?;
        check::positive(&ap, "k1", a.k1)?;
        check::all_positive(&ap, "k2", &a.k2)
    }
}

impl Validate for Controllers {
    fn validate(&self, path: &str) -> Result<(), ConfigError> {
        self.iibsmc.validate(&format!("{path}.iibsmc"))?;
        self.pid.validate(&format!("{path}.pid"))?;
        self.qism.validate(&format!("{path}.qism"))?;
        self.rabc.validate(&format!("{path}.rabc"))?;
        self.geometric.validate(&format!("{path}.geometric"))?;
        self.indi.validate(&format!("{path}.indi"))
    }
}
