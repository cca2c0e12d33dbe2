//! The controllers skyloop flies, by the names the command line, launch files, sweeps and
//! reports use. Each law declares its [`Law`] beside its code; [`ALL`] registers it. Adding a
//! law is its own file and one line here; nothing else names the laws.

use skyloop_types::{ConfigError, check};

use crate::Law;
use crate::{baselines, iibsmc, indi};

/// Every law, in the order Table II and the suite report them.
pub static ALL: [&Law; 8] = [
    &iibsmc::LAW,
    &baselines::pid::LAW,
    &baselines::qism::LAW,
    &baselines::rabc::LAW,
    &baselines::geometric::LAW,
    &baselines::pid::EQUIVALENT,
    &indi::LAW,
    &iibsmc::FIXED,
];

/// The law called `name`, or an error naming the field and every law.
pub fn named(name: &str) -> Result<&'static Law, ConfigError> {
    check::named("controller", ALL, |l| l.name, name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique_and_found() {
        for l in ALL {
            assert_eq!(named(l.name).unwrap(), l);
            assert_eq!(ALL.iter().filter(|m| m.name == l.name).count(), 1, "{l}");
        }
    }

    #[test]
    fn an_unknown_law_lists_the_names() {
        let e = named("lqr").unwrap_err().to_string();
        assert!(
            e.contains("controller") && e.contains("iibsmc, pid, qism, rabc, geometric"),
            "{e}"
        );
    }

    /// Every law of [`ALL`] flies the whole loop (position law → q_d, thrust →
    /// attitude law → torque) on a rigid body: a 2 m circle with feed-forward, a constant
    /// wind-like disturbance, and from t = 5 s the wrong model (m̂ = 0.8 m, Ĵ = 1.2 J), which
    /// is a −0.2 g/0.8 = −2.45 m/s² step on z. Through the position loops (poles ≈ −1, −2.3 ±
    /// 0.9j) such a step peaks near 0.07 s² × 2.45 ≈ 0.17 m; 0.3 m leaves room for the attitude
    /// lag and the circle. After 40 s every law is back within 2 cm, QISM the last: beyond its
    /// switching amplitude its error decays at k, (2.45 − 1.6)/c0 e^{−0.063 × 35} ≈ 1.5 cm.
    #[test]
    fn every_controller_flies_the_full_loop_with_the_wrong_model() {
        use crate::testing::{G, model};
        use crate::{Model, Reference, State};
        use nalgebra::{UnitQuaternion, Vector3};
        use skyloop_types::{Controllers, Vehicle};
        let truth = model();
        let (m, j) = (truth.mass, truth.inertia);
        let wrong = Model {
            mass: 0.8 * m,
            inertia: 1.2 * j,
            ..truth
        };
        let delta = Vector3::new(0.77, 0.0, 0.0);
        let d = Vector3::new(0.0, 0.01, 0.0);
        for law in ALL {
            let mut c = law.build(&Controllers::default(), &Vehicle::default());
            let dt = 1e-3;
            let (mut p, mut v, mut q, mut w) = (
                Vector3::new(2.0, 0.0, 0.0),
                Vector3::zeros(),
                UnitQuaternion::identity(),
                Vector3::zeros(),
            );
            let (mut worst, mut worst_late) = (0.0f64, 0.0f64);
            for k in 0..60_000 {
                let t = k as f64 * dt;
                let om = 2.0 * std::f64::consts::PI / 20.0;
                let r = Reference {
                    p: Vector3::new(2.0 * (om * t).cos(), 2.0 * (om * t).sin(), 0.0),
                    v: Vector3::new(-2.0 * om * (om * t).sin(), 2.0 * om * (om * t).cos(), 0.0),
                    a: Vector3::new(
                        -2.0 * om * om * (om * t).cos(),
                        -2.0 * om * om * (om * t).sin(),
                        0.0,
                    ),
                    yaw: 0.0,
                };
                let belief = if t < 5.0 { truth } else { wrong };
                let s = State {
                    p,
                    v,
                    q,
                    omega: w,
                    acceleration: None,
                };
                let pos = c.position.step(&s, &r, &belief, dt);
                let att = c
                    .attitude
                    .step(&s, &pos.q_d, &pos.omega_d, pos.thrust, &belief, dt);
                let acc = q * Vector3::z() * (pos.thrust / m) - Vector3::z() * G + delta;
                let w_dot = (att.torque + d - w.cross(&j.component_mul(&w))).component_div(&j);
                p += v * dt;
                v += acc * dt;
                q *= UnitQuaternion::from_scaled_axis(w * dt);
                w += w_dot * dt;
                let e = (p - r.p).norm();
                assert!(e.is_finite(), "{law}: diverged at {t}");
                if t > 5.0 {
                    worst = worst.max(e);
                }
                if t > 40.0 {
                    worst_late = worst_late.max(e);
                }
            }
            assert!(
                worst < 0.3 && worst_late < 0.02,
                "{law}: worst {worst} m after 5 s, {worst_late} m after 40 s"
            );
        }
    }
}
