//! Reference trajectories: hover, the paper's periodic 3D square (Section V), a circle and a
//! figure-eight. Pure functions of time — no state, no IPC — so that a process shell can
//! publish the reference ahead of the lockstep tick. [`guidance`] flies them under remote
//! command, [`node`] puts guidance behind its samples and [`process`] behind shared memory.
//!
//! Every trajectory hovers at `hover_position_m` before `start_s` and leaves it C²-smoothly
//! (position, velocity and acceleration continuous), so the controller's feed-forward never
//! sees a step:
//!
//! - **Square** (paper): `p = C_i + (C_{i+1} − C_i) s(τ)` with the quintic
//!   `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`, whose s′ and s″ vanish at both ends, so the reference
//!   stops at every vertex. The first leg departs from `hover_position_m` instead of C1
//!   (identical to the paper when, as in Section V, the hover point is C1); the lap then
//!   repeats C1 → C2 → C3 → C4 → C1 with period `4·leg_s`.
//! - **Circle / figure-eight**: the curve starts at its point nearest `hover_position_m`.
//!   Over the first `period_s` the phase rate ramps from 0 to `2π/period_s` with the same
//!   quintic (`φ̇ = ω s(τ)`, so φ̈ and φ⃛ vanish at both ends of the ramp), and any offset
//!   between the hover point and that curve point (e.g. a different altitude) is blended
//!   out with `(1 − s(τ))`. The ramp covers half a lap; afterwards the curve is periodic.

#![forbid(unsafe_code)]

pub mod feasibility;
pub mod guidance;
pub mod node;
pub mod process;

use std::f64::consts::TAU;

use nalgebra::Vector3;
use skyloop_types::{MissionParams, Trajectory};

/// The reference at one instant: position (m), velocity (m/s), acceleration (m/s²) and
/// heading ψ_d (rad), in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferencePoint {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub a: Vector3<f64>,
    pub yaw: f64,
}

/// A reference trajectory, evaluated at any time with [`Mission::reference`].
#[derive(Debug, Clone)]
pub struct Mission {
    hover: Vector3<f64>,
    start: f64,
    yaw: f64,
    path: Path,
}

#[derive(Debug, Clone)]
enum Path {
    Hover,
    Square {
        leg: f64,
        c: [Vector3<f64>; 4],
    },
    Curve {
        shape: Shape,
        center: Vector3<f64>,
        period: f64,
        phase0: f64,
        offset: Vector3<f64>,
    },
}

/// A closed horizontal curve `f(φ)`, 2π-periodic, about the origin.
#[derive(Debug, Clone, Copy)]
enum Shape {
    /// `r (cos φ, sin φ, 0)`, counter-clockwise seen from above.
    Circle { r: f64 },
    /// Lemniscate of Gerono `r (sin φ, sin φ cos φ, 0)`: half width r along x, r/2 along y,
    /// crossing at the centre.
    Gerono { r: f64 },
}

impl Shape {
    /// `f(φ)`, `f′(φ)`, `f″(φ)`.
    fn eval(self, phi: f64) -> [Vector3<f64>; 3] {
        let (s, c) = phi.sin_cos();
        match self {
            Shape::Circle { r } => [
                r * Vector3::new(c, s, 0.0),
                r * Vector3::new(-s, c, 0.0),
                r * Vector3::new(-c, -s, 0.0),
            ],
            Shape::Gerono { r } => {
                let (s2, c2) = (2.0 * phi).sin_cos();
                [
                    r * Vector3::new(s, 0.5 * s2, 0.0),
                    r * Vector3::new(c, c2, 0.0),
                    r * Vector3::new(-s, -2.0 * s2, 0.0),
                ]
            }
        }
    }
}

/// The quintic `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` and its first two derivatives.
fn quintic(tau: f64) -> [f64; 3] {
    let t2 = tau * tau;
    [
        t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau)),
        30.0 * t2 * (1.0 - tau) * (1.0 - tau),
        60.0 * tau * (1.0 + tau * (-3.0 + 2.0 * tau)),
    ]
}

/// `∫₀^τ s = 2.5τ⁴ − 3τ⁵ + τ⁶` (equals ½ at τ = 1).
fn quintic_integral(tau: f64) -> f64 {
    let t4 = tau.powi(4);
    t4 * (2.5 + tau * (-3.0 + tau))
}

impl Mission {
    pub fn new(params: &MissionParams) -> Self {
        let hover = Vector3::from(params.hover_position_m);
        let path = match params.trajectory {
            Trajectory::Hover => Path::Hover,
            Trajectory::Square => Path::Square {
                leg: params.leg_s,
                c: params.vertices_m.map(Vector3::from),
            },
            Trajectory::Circle | Trajectory::FigureEight => {
                let r = params.radius_m;
                let shape = match params.trajectory {
                    Trajectory::Circle => Shape::Circle { r },
                    _ => Shape::Gerono { r },
                };
                let center = Vector3::from(params.center_m);
                let phase0 = nearest_phase(shape, hover - center);
                let offset = hover - center - shape.eval(phase0)[0];
                Path::Curve {
                    shape,
                    center,
                    period: params.period_s,
                    phase0,
                    offset,
                }
            }
        };
        Self {
            hover,
            start: params.start_s,
            yaw: params.yaw_rad,
            path,
        }
    }

    /// The reference at simulated time `t`, s.
    pub fn reference(&self, t: f64) -> ReferencePoint {
        let u = t - self.start;
        let zero = Vector3::zeros();
        let (p, v, a) = match self.path {
            _ if u <= 0.0 => (self.hover, zero, zero),
            Path::Hover => (self.hover, zero, zero),
            Path::Square { leg, ref c } => {
                let t_r = u.rem_euclid(4.0 * leg);
                // Rounding can put t_r/leg at exactly 4: that is τ = 1 of the last leg.
                let i = ((t_r / leg).floor() as usize).min(3);
                let [s, ds, dds] = quintic(t_r / leg - i as f64);
                let from = if u < leg { self.hover } else { c[i] };
                let d = c[(i + 1) % 4] - from;
                (from + d * s, d * (ds / leg), d * (dds / (leg * leg)))
            }
            Path::Curve {
                shape,
                center,
                period,
                phase0,
                offset,
            } => {
                let w = TAU / period;
                let (phi, dphi, ddphi, blend) = if u < period {
                    let tau = u / period;
                    let [s, ds, dds] = quintic(tau);
                    let blend = [1.0 - s, -ds / period, -dds / (period * period)];
                    (
                        phase0 + w * period * quintic_integral(tau),
                        w * s,
                        w * ds / period,
                        blend,
                    )
                } else {
                    // φ = φ0 + ω T/2 + ω (u − T), wrapped to one lap for precision.
                    (
                        phase0 + w * (u - 0.5 * period).rem_euclid(period),
                        w,
                        0.0,
                        [0.0; 3],
                    )
                };
                let [f, df, ddf] = shape.eval(phi);
                (
                    center + f + offset * blend[0],
                    df * dphi + offset * blend[1],
                    ddf * (dphi * dphi) + df * ddphi + offset * blend[2],
                )
            }
        };
        ReferencePoint {
            p,
            v,
            a,
            yaw: self.yaw,
        }
    }
}

/// The phase of the curve point nearest `x` (relative to the centre): a coarse search,
/// since the residual offset is blended out anyway.
fn nearest_phase(shape: Shape, x: Vector3<f64>) -> f64 {
    const N: usize = 3600;
    (0..N)
        .map(|k| TAU * k as f64 / N as f64)
        .min_by(|&a, &b| {
            let d = |phi| (shape.eval(phi)[0] - x).norm_squared();
            d(a).total_cmp(&d(b))
        })
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests;
