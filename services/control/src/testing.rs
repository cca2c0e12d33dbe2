//! The test rig of the control laws: a rigid body for a position or an attitude law alone, the
//! poles a law's loop has (identified from its flight) against the ones its tuning claims, and
//! the settling bounds those poles imply (Table I's model and gains).

use nalgebra::{Complex, DMatrix, DVector, UnitQuaternion, Vector3};
use skyloop_types::IiBsmcGains;

use crate::tuning::Cubic;
use crate::{AttitudeLaw, AttitudeOutput, Model, PositionLaw, PositionOutput, Reference, State};

pub const G: f64 = 9.81;
/// The constant disturbances of the rejection tests: within every law's reach, including
/// QISM's switching amplitude of 1.6 m/s² (rad/s² per unit inertia: 1.07, 0.8, 0.77).
pub const DELTA: Vector3<f64> = Vector3::new(0.8, -0.5, 1.5);
pub const TORQUE: Vector3<f64> = Vector3::new(0.008, -0.006, 0.01);
/// 1° as a fraction of a 90° initial error.
pub const ONE_DEGREE_OF_90: f64 = 1.0 / 90.0;

/// Table I's vehicle, as a correct model.
pub fn model() -> Model {
    Model {
        mass: 0.65,
        inertia: Vector3::new(0.0075, 0.0075, 0.013),
        gravity: G,
    }
}

pub fn tuning() -> (IiBsmcGains, [f64; 3]) {
    crate::tuning::table_i()
}

/// Point mass `ë = u_p − g e3 + Δ` tracking a reference at rest at the origin; `each`
/// sees (t, p, v, output) after every step.
pub fn fly_position(
    law: &mut dyn PositionLaw,
    p0: Vector3<f64>,
    delta: Vector3<f64>,
    seconds: f64,
    dt: f64,
    mut each: impl FnMut(f64, &Vector3<f64>, &Vector3<f64>, &PositionOutput),
) {
    let r = Reference {
        p: Vector3::zeros(),
        v: Vector3::zeros(),
        a: Vector3::zeros(),
        yaw: 0.0,
    };
    let (mut p, mut v) = (p0, Vector3::zeros());
    for k in 0..(seconds / dt).round() as usize {
        let out = law.step(
            &State {
                p,
                v,
                q: UnitQuaternion::identity(),
                omega: Vector3::zeros(),
                acceleration: None,
            },
            &r,
            &model(),
            dt,
        );
        v += (out.accel_cmd - Vector3::z() * G + delta) * dt;
        p += v * dt;
        each((k + 1) as f64 * dt, &p, &v, &out);
    }
}

/// Rigid body `J ω̇ = −ω × Jω + Γ + d`, `q̇ = ½ q ⊗ ω` (exact exponential map per step),
/// holding q_d = identity; `each` sees (t, q, ω, output) after every step.
pub fn fly_attitude(
    law: &mut dyn AttitudeLaw,
    q0: UnitQuaternion<f64>,
    d: Vector3<f64>,
    seconds: f64,
    dt: f64,
    mut each: impl FnMut(f64, &UnitQuaternion<f64>, &Vector3<f64>, &AttitudeOutput),
) {
    let m = model();
    let j = m.inertia;
    let (mut q, mut w) = (q0, Vector3::zeros());
    for k in 0..(seconds / dt).round() as usize {
        let out = law.step(
            &State {
                p: Vector3::zeros(),
                v: Vector3::zeros(),
                q,
                omega: w,
                acceleration: None,
            },
            &UnitQuaternion::identity(),
            &Vector3::zeros(),
            m.mass * m.gravity,
            &m,
            dt,
        );
        let w_dot = (out.torque + d - w.cross(&j.component_mul(&w))).component_div(&j);
        q *= UnitQuaternion::from_scaled_axis(w * dt);
        w += w_dot * dt;
        each((k + 1) as f64 * dt, &q, &w, &out);
    }
}

/// Roots of the monic `s^n + c[0] s^{n−1} + … + c[n−1]`: eigenvalues of its companion matrix.
pub fn roots(c: &[f64]) -> Vec<Complex<f64>> {
    let n = c.len();
    let mut m = DMatrix::zeros(n, n);
    for (i, ci) in c.iter().enumerate() {
        m[(0, i)] = -ci;
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    m.complex_eigenvalues().iter().copied().collect()
}

pub fn cubic_poles(t: &Cubic) -> Vec<Complex<f64>> {
    roots(&[t.a2, t.a1, t.a0])
}

/// The poles of the n-th order linear system whose free response is `y` (sampled every
/// `period` s): a noise-free response obeys `y_{k+n} = −Σ a_i y_{k+i}` exactly, where
/// `z^n + a_{n−1} z^{n−1} + … + a_0` has the roots `e^{s T}`. Least squares over every
/// window, then `s = ln z / T`.
pub fn identified_poles(y: &[f64], n: usize, period: f64) -> Vec<Complex<f64>> {
    let rows = y.len() - n;
    let a = DMatrix::from_fn(rows, n, |r, c| y[r + c]);
    let b = DVector::from_fn(rows, |r, _| -y[r + n]);
    let coef = a.svd(true, true).solve(&b, 1e-300).expect("SVD solves");
    // coef[i] multiplies z^i; `roots` wants the highest power first.
    let c: Vec<f64> = (0..n).rev().map(|i| coef[i]).collect();
    roots(&c).into_iter().map(|z| z.ln() / period).collect()
}

/// Each claimed pole has a found one within `tol(claimed)`.
pub fn assert_poles(
    found: &[Complex<f64>],
    claimed: &[Complex<f64>],
    tol: impl Fn(Complex<f64>) -> f64,
    what: &str,
) {
    assert_eq!(found.len(), claimed.len());
    let mut left = found.to_vec();
    for c in claimed {
        let (i, d) = left
            .iter()
            .enumerate()
            .map(|(i, f)| (i, (f - c).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        assert!(
            d <= tol(*c),
            "{what}: claimed pole {c} is {d:.2e} from the nearest found; found {found:?}"
        );
        left.remove(i);
    }
}

/// The simulated loop is discrete (explicit Euler at dt), so its poles are the continuous
/// ones plus O(|s| dt)·|s| (≈ 1e-3 relative here). Identifying at dt and dt/2 and
/// extrapolating (2 s(dt/2) − s(dt)) leaves O((|s| dt)²) ≤ 1e-5 relative; the second-order
/// terms of the 1e-6 excitation add ~1e-6. [`pole_tol`] allows 3e-5 |s|.
fn richardson(identify: impl Fn(f64) -> Vec<Complex<f64>>, dt: f64) -> Vec<Complex<f64>> {
    let (coarse, fine) = (identify(dt), identify(dt / 2.0));
    fine.iter()
        .map(|f| {
            let c = coarse
                .iter()
                .min_by(|a, b| (*a - f).norm().total_cmp(&(*b - f).norm()))
                .unwrap();
            2.0 * f - c
        })
        .collect()
}

pub fn pole_tol(s: Complex<f64>) -> f64 {
    3e-5 * s.norm()
}

/// Poles of a position law, identified on the x axis from a 1e-6 m initial error plus a
/// 1e-6 m/s² disturbance step (small: tanh and |z| are linear there; both excite every
/// mode, the integral one included).
pub fn position_poles(make: impl Fn() -> Box<dyn PositionLaw>, order: usize) -> Vec<Complex<f64>> {
    let (period, seconds) = (0.05, 12.0);
    richardson(
        |dt| {
            let every = (period / dt).round() as usize;
            let (mut y, mut k) = (vec![1e-6], 0);
            fly_position(
                make().as_mut(),
                Vector3::new(1e-6, 0.0, 0.0),
                Vector3::new(1e-6, 0.0, 0.0),
                seconds,
                dt,
                |_, p, _, _| {
                    k += 1;
                    if k % every == 0 {
                        y.push(p.x);
                    }
                },
            );
            identified_poles(&y, order, period)
        },
        2e-4,
    )
}

/// The same for an attitude law about the body x axis (θ = 2 q_x). The torque step,
/// 3e-6 N·m ≈ 1e-6 rad × J b0, excites the slow integral/estimator mode (−1) as much as
/// the 1e-6 rad initial error excites the fast pair.
pub fn attitude_poles(make: impl Fn() -> Box<dyn AttitudeLaw>, order: usize) -> Vec<Complex<f64>> {
    let (period, seconds) = (0.004, 6.0);
    richardson(
        |dt| {
            let every = (period / dt).round() as usize;
            let q0 = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1e-6);
            let (mut y, mut k) = (vec![2.0 * q0.i], 0);
            fly_attitude(
                make().as_mut(),
                q0,
                Vector3::new(3e-6, 0.0, 0.0),
                seconds,
                dt,
                |_, q, _, _| {
                    k += 1;
                    if k % every == 0 {
                        y.push(2.0 * q.i);
                    }
                },
            );
            identified_poles(&y, order, period)
        },
        1e-4,
    )
}

/// Settling bound of a linear loop with these poles whose response to a unit initial
/// error (at rest, integrators empty) is `E(s) = (s² + n1 s + n0)/P(s)`: with the residues
/// r_i = N(p_i)/P'(p_i), |e(t)| ≤ Σ|r_i| e^{−σ t} (σ the slowest decay), below `level`
/// after ln(Σ|r_i| / level)/σ.
pub fn settling_bound(poles: &[Complex<f64>], n1: f64, n0: f64, level: f64) -> f64 {
    let amplitude: f64 = poles
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let dp: Complex<f64> = poles
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, &q)| p - q)
                .product();
            ((p * p + p * n1 + n0) / dp).norm()
        })
        .sum();
    let sigma = poles.iter().map(|p| -p.re).fold(f64::INFINITY, f64::min);
    (amplitude / level).ln() / sigma
}

/// Runs a position law from a 1 m error on every axis for `seconds`; returns the time after
/// which |e| stays below 1 cm, and the estimate and error after `seconds` under `delta`.
pub fn step_and_disturbance(
    mut make: impl FnMut() -> Box<dyn PositionLaw>,
    delta: Vector3<f64>,
    seconds: f64,
) -> (f64, Vector3<f64>, Vector3<f64>) {
    let dt = 1e-3;
    let mut last_out = 0.0;
    fly_position(
        make().as_mut(),
        Vector3::new(1.0, -1.0, 1.0),
        Vector3::zeros(),
        seconds,
        dt,
        |t, p, _, _| {
            if p.amax() >= 0.01 {
                last_out = t;
            }
        },
    );
    let (mut est, mut err) = (Vector3::zeros(), Vector3::zeros());
    fly_position(
        make().as_mut(),
        Vector3::zeros(),
        delta,
        seconds,
        dt,
        |_, p, _, out| {
            est = out.delta_hat;
            err = *p;
        },
    );
    (last_out, est, err)
}

/// Runs an attitude law from 90° about a tilted axis for `seconds`; returns the time after
/// which the angle stays below 1°, and the estimate and angle after `reject_seconds` under a
/// torque `d`.
pub fn attitude_from_90_deg(
    mut make: impl FnMut() -> Box<dyn AttitudeLaw>,
    d: Vector3<f64>,
    seconds: f64,
    reject_seconds: f64,
) -> (f64, Vector3<f64>, f64) {
    let dt = 1e-3;
    let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, -1.0, 0.5));
    let mut last_out = 0.0;
    fly_attitude(
        make().as_mut(),
        UnitQuaternion::from_axis_angle(&axis, std::f64::consts::FRAC_PI_2),
        Vector3::zeros(),
        seconds,
        dt,
        |t, q, _, _| {
            if q.angle() >= 1f64.to_radians() {
                last_out = t;
            }
        },
    );
    let (mut est, mut angle) = (Vector3::zeros(), 0.0);
    fly_attitude(
        make().as_mut(),
        UnitQuaternion::identity(),
        d,
        reject_seconds,
        dt,
        |_, q, _, out| {
            est = out.delta_hat;
            angle = q.angle();
        },
    );
    (last_out, est, angle)
}
