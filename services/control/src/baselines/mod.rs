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
