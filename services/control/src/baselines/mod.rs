//! Baseline controllers of Table II and the modern reference: PID cascade, QISM, RABC,
//! geometric SE(3); and the PID that I&I-BSMC equals inside its boundary layer.

pub mod geometric;
pub mod pid;
pub mod qism;
pub mod rabc;

use nalgebra::Vector3;

/// The torque that gives body angular acceleration `accel` on the model inertia `j`:
/// Euler's equation solved for Γ, `Γ = ω × Ĵω + Ĵ ω̇`.
pub(crate) fn torque_for(w: &Vector3<f64>, j: &Vector3<f64>, accel: &Vector3<f64>) -> Vector3<f64> {
    w.cross(&j.component_mul(w)) + j.component_mul(accel)
}

/// What the table-driven tests hold a baseline to, each figure derived in the law's own file
/// (its `tests::case`): the poles its tuning claims for each loop, and the times within which
/// a 1 m position step settles to 1 cm and a 90° attitude error to 1°, which those poles and the
/// law's zeros bound.
#[cfg(test)]
pub(crate) struct Case {
    pub name: &'static str,
    pub position: Box<dyn Fn() -> Box<dyn crate::PositionLaw>>,
    pub attitude: Box<dyn Fn() -> Box<dyn crate::AttitudeLaw>>,
    pub position_poles: Vec<nalgebra::Complex<f64>>,
    pub attitude_poles: Vec<nalgebra::Complex<f64>>,
    pub step_bound_s: f64,
    pub attitude_bound_s: f64,
    /// How long the constant torque is then flown against, s.
    pub reject_s: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::*;

    fn cases() -> [Case; 4] {
        [
            pid::tests::case(),
            qism::tests::case(),
            rabc::tests::case(),
            geometric::tests::case(),
        ]
    }

    #[test]
    fn every_baseline_has_the_poles_its_tuning_claims() {
        for c in cases() {
            assert_poles(
                &position_poles(|| (c.position)(), 3),
                &c.position_poles,
                pole_tol,
                &format!("{} position", c.name),
            );
            assert_poles(
                &attitude_poles(|| (c.attitude)(), 3),
                &c.attitude_poles,
                pole_tol,
                &format!("{} attitude", c.name),
            );
        }
    }

    /// Settled within its bound, and a constant disturbance estimated and rejected: no error
    /// left beyond 0.1 mm, the estimate within 1 mm/s² of it.
    #[test]
    fn every_baseline_settles_a_1m_step_and_rejects_a_constant_disturbance() {
        for c in cases() {
            let bound = c.step_bound_s;
            let (settled, est, err) = step_and_disturbance(|| (c.position)(), DELTA, 6.0 * bound);
            assert!(
                settled < bound,
                "{}: settled at {settled} s, bound {bound} s",
                c.name
            );
            assert!(
                err.amax() < 1e-4 && (est - DELTA).amax() < 1e-3,
                "{}: err {err:?} est {est:?}",
                c.name
            );
        }
    }

    #[test]
    fn every_baseline_attitude_converges_from_90_degrees_and_rejects_a_torque() {
        for c in cases() {
            let bound = c.attitude_bound_s;
            let (settled, est, angle) =
                attitude_from_90_deg(|| (c.attitude)(), TORQUE, 6.0 * bound, c.reject_s);
            assert!(
                settled < bound,
                "{}: settled at {settled} s, bound {bound} s",
                c.name
            );
            assert!(
                angle < 1e-4 && (est - TORQUE).amax() < 1e-4 * TORQUE.amax() + 1e-6,
                "{}: angle {angle} est {est:?}",
                c.name
            );
        }
    }
}
