//! The tuning rule of the baselines (`docs/tuning.md`): the closed-loop polynomials of the
//! I&I-BSMC law linearised (Table I), and the gains that give each baseline the same ones. The
//! `Default` of every baseline's gains in `skyloop_types` is this rule applied to Table I,
//! written out as numbers; a test here keeps the two equal.

use skyloop_types::{
    GeometricGains, IiAttitudeGains, IiBsmcGains, IiPositionGains, PidGains, PositionForm,
    QismGains, RabcGains, Vehicle,
};

/// The monic cubic `s³ + a2 s² + a1 s + a0`: a closed loop's characteristic polynomial per axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cubic {
    pub a2: f64,
    pub a1: f64,
    pub a0: f64,
}

impl Cubic {
    pub fn eval(&self, s: f64) -> f64 {
        ((s + self.a2) * s + self.a1) * s + self.a0
    }

    /// Its real roots, ascending: one by bisection (the cubic changes sign across the Cauchy
    /// bound), the others from the deflated quadratic.
    pub fn real_roots(&self) -> Vec<f64> {
        let bound = 1.0 + self.a2.abs().max(self.a1.abs()).max(self.a0.abs());
        let (mut lo, mut hi) = (-bound, bound);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if self.eval(mid) < 0.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        let r = 0.5 * (lo + hi);
        // s³ + a2 s² + a1 s + a0 = (s − r)(s² + b s + c)
        let (b, c) = (self.a2 + r, self.a1 + r * (self.a2 + r));
        let disc = b * b - 4.0 * c;
        let mut roots = vec![r];
        if disc >= 0.0 {
            roots.extend([(-b - disc.sqrt()) / 2.0, (-b + disc.sqrt()) / 2.0]);
        }
        // Deflation passes r's rounding on; a Newton step on the cubic itself removes it.
        let slope = |s: f64| (3.0 * s + 2.0 * self.a2) * s + self.a1;
        for x in &mut roots {
            for _ in 0..3 {
                if slope(*x) != 0.0 {
                    *x -= self.eval(*x) / slope(*x);
                }
            }
        }
        roots.sort_by(f64::total_cmp);
        roots
    }
}

/// The linear PID `u_p = g e3 + a_d − kp e − kd ė − ki ∫e` (e = p − p_d) that I&I-BSMC's
/// position law equals inside its boundary layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquivalentPidGains {
    pub kp: [f64; 3],
    pub kd: [f64; 3],
    pub ki: [f64; 3],
}

/// I&I-BSMC's position law (eqs 25–27) with `tanh(s/w) ≈ s/w`, per axis.
///
/// With `K = Q1/w + Q2`, `e2 = ė + ρe`, `s = ė + (ρ+γ)e`, eq 27 reads
/// `u − g − a_d = −Δ̂_e − c0 e − c1 ė` where, printed, `c0 = 1 + γρ + K(ρ+γ)`,
/// `c1 = γ − ρ + K` (from `(ρ²+1)e + (γ−ρ)e2 + K s`); corrected, `c0 = 1 + K(ρ+γ)`,
/// `c1 = ρ + γ + K`. Eq 25 then gives `Δ̂̇ = −λ(u − g − a_d + Δ̂_e ∓ ρė) = λ(c0 e + (γ+K) ė)` in
/// both readings (the ∓ρė cancels the ρ in c1), so for Δ̂(0) = 0, e(0) = 0:
/// `Δ̂_e = Δ̂ + λ e2 = λ(γ + K + ρ) e + λ ė + λ c0 ∫e`, and
/// `kd = λ + c1`, `kp = λρ + c0 + λ(γ + K)`, `ki = λ c0`.
/// Printed, that is kd = λ + γ − ρ + K, kp = λρ + 1 + γρ + K(ρ+γ) + λ(γ+K), ki = λ(1 + γρ + K(ρ+γ)).
pub fn iibsmc_equivalent_pid(g: &IiPositionGains) -> EquivalentPidGains {
    let axis = |i: usize| {
        let (lambda, rho, gamma) = (g.lambda[i], g.rho[i], g.gamma[i]);
        let k = g.q1[i] / g.boundary_layer + g.q2[i];
        let (c0, c1) = match g.law {
            PositionForm::Printed => (1.0 + gamma * rho + k * (rho + gamma), gamma - rho + k),
            PositionForm::Corrected => (1.0 + k * (rho + gamma), rho + gamma + k),
        };
        (
            lambda * rho + c0 + lambda * (gamma + k),
            lambda + c1,
            lambda * c0,
        )
    };
    let a: [(f64, f64, f64); 3] = std::array::from_fn(axis);
    EquivalentPidGains {
        kp: a.map(|x| x.0),
        kd: a.map(|x| x.1),
        ki: a.map(|x| x.2),
    }
}

/// I&I-BSMC's linearised position loop per axis: `s³ + kd s² + kp s + ki`, the target of every
/// baseline's position law. Table I: s³ + 5.7 s² + 11.18 s + 6.648, poles −1.064, −2.318 ± 0.935j.
pub fn position_targets(g: &IiPositionGains) -> [Cubic; 3] {
    let p = iibsmc_equivalent_pid(g);
    std::array::from_fn(|i| Cubic {
        a2: p.kd[i],
        a1: p.kp[i],
        a0: p.ki[i],
    })
}

/// The I&I attitude law (eqs 47–49) linearised about q̃ = 1 per axis, in θ ≈ 2 q̃_v.
///
/// With `T(q̃) ≈ ½ I`, `e1 = θ/2`, `e2 = θ̇ + αθ/2` and the α term of eq 47 read `α A q̃̇_v`
/// (A = J by default, docs/paper-notes.md (e); A = 1 as printed), eq 49 gives
/// `J θ̈ = −Δ̂ − J(λ + α/2 + K2) θ̇ − (J(λ + K2) α/2 + K1/2) θ` and eq 47
/// `Δ̂̇ = λ((J K2 + α(J − A)/2) θ̇ + (J K2 α/2 + K1/2) θ)`. So, with `b0 = K2 α/2 + K1/(2J)`,
/// `a2 = λ + α/2 + K2`, `a1 = λ(α/2 + K2) + b0 + λα(1 − A/J)/2`, `a0 = λ b0`; for A = J this is
/// `(s + λ)(s² + (α/2 + K2) s + b0)`, the estimator pole times the backstepping pair.
/// Table I: roll/pitch poles −1, −12.59, −32.66; yaw −1, −10.51, −22.74.
pub fn attitude_targets(g: &IiAttitudeGains, inertia: &[f64; 3]) -> [Cubic; 3] {
    std::array::from_fn(|i| {
        let (lambda, alpha, k2, j) = (g.lambda[i], g.alpha, g.k2[i], inertia[i]);
        let a_over_j = match g.alpha_term {
            skyloop_types::AlphaTerm::WithInertia => 1.0,
            skyloop_types::AlphaTerm::Printed => 1.0 / j,
        };
        let b0 = k2 * alpha / 2.0 + g.k1 / (2.0 * j);
        Cubic {
            a2: lambda + alpha / 2.0 + k2,
            a1: lambda * (alpha / 2.0 + k2) + b0 + lambda * alpha * (1.0 - a_over_j) / 2.0,
            a0: lambda * b0,
        }
    })
}

/// The poles fix the denominator only. Every structure here answers an initial error (at rest,
/// integrators empty) with `E(s) = (s² + a2 s + n0)/P(s)`, and a step of the reference acts
/// like one (the laws feed back errors), so n0 sets how much a reference change excites the slow
/// integral/estimator mode. Where the match leaves a discrete choice, the sub-rule takes the n0
/// nearest I&I-BSMC's (whose attitude loop hardly excites that mode: residue 7e-4 at −λ_R).
/// I&I-BSMC's n0 comes from `Δ̂ = λ(γ + K)(e − e(0)) + …` (position) and
/// `Δ̂ = λ(J K2 + α(J − A)/2)(θ − θ(0)) + …` (attitude).
pub fn position_numerators(g: &IiPositionGains) -> [f64; 3] {
    std::array::from_fn(|i| g.lambda[i] * (g.gamma[i] + g.q1[i] / g.boundary_layer + g.q2[i]))
}

/// See [`position_numerators`]. Table I: 45, 45, 33 (= λ_R K2).
pub fn attitude_numerators(g: &IiAttitudeGains, inertia: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| {
        let a_over_j = match g.alpha_term {
            skyloop_types::AlphaTerm::WithInertia => 1.0,
            skyloop_types::AlphaTerm::Printed => 1.0 / inertia[i],
        };
        g.lambda[i] * (g.k2[i] + g.alpha * (1.0 - a_over_j) / 2.0)
    })
}

/// Gains (outer P `k`, inner P, inner I) of a P → PI cascade whose loop
/// `s³ + kvp s² + (kvp k + kvi) s + kvi k` is `t`, or the nearest it can realise; its n0 is kvi.
///
/// The cascade's controller zeros, −k and −kvi/kvp, are real, so it needs `a1 ≥ 2√(a2 a0)`.
/// When that holds it matches exactly: `kvp = a2` and k a root of `a2 k² − a1 k + a0`, the one
/// whose kvi = a0/k is nearer `n0` (attitude: k = 8.87, kvi = 46.4 against n0 = 45; the other
/// root, k = 1.0, would give kvi = 410). When it does not (I&I-BSMC's position loop: a1 = 11.18
/// < 12.31), it keeps a2 (the sum of the poles: damping) and a0 (their product: the integral
/// action against slow disturbances) and raises a1 to 2√(a2 a0): a double zero at √(a0/a2).
fn cascade(t: &Cubic, n0: f64) -> (f64, f64, f64) {
    let a1 = t.a1.max(2.0 * (t.a2 * t.a0).sqrt());
    let disc = (a1 * a1 - 4.0 * t.a2 * t.a0).max(0.0);
    let k = [
        (a1 + disc.sqrt()) / (2.0 * t.a2),
        (a1 - disc.sqrt()) / (2.0 * t.a2),
    ]
    .into_iter()
    .min_by(|a, b| (t.a0 / a - n0).abs().total_cmp(&(t.a0 / b - n0).abs()))
    .expect("two candidates");
    (k, t.a2, t.a0 / k)
}

/// PID cascade: see [`cascade`]; no D terms (the rule needs none).
pub fn tuned_pid(ii: &IiBsmcGains, inertia: &[f64; 3]) -> PidGains {
    let (pn, an) = (
        position_numerators(&ii.position),
        attitude_numerators(&ii.attitude, inertia),
    );
    let pos: [_; 3] = std::array::from_fn(|i| cascade(&position_targets(&ii.position)[i], pn[i]));
    let att: [_; 3] =
        std::array::from_fn(|i| cascade(&attitude_targets(&ii.attitude, inertia)[i], an[i]));
    PidGains {
        position_p: pos.map(|c| c.0),
        velocity_p: pos.map(|c| c.1),
        velocity_i: pos.map(|c| c.2),
        velocity_d: [0.0; 3],
        attitude_p: att.map(|c| c.0),
        rate_p: att.map(|c| c.1),
        rate_i: att.map(|c| c.2),
        rate_d: [0.0; 3],
        gyroscopic_compensation: true,
    }
}

/// QISM: linearised, `ṡ = −K' s` with `K' = Q/w + k`, and s = ė + c1 e + c0 ∫e, so the loop is
/// `(s + K')(s² + c1 s + c0)`: it matches exactly when the target has a real root.
///
/// K' takes the real root nearest I&I's estimator rate λ: in both laws it is the mode through
/// which a disturbance is learnt (I&I: `ż = −λ z`; QISM: `ṡ = −K' s + Δ`). Position: the only
/// real root, 1.0644; attitude: exactly λ_R = 1. The surface takes the remaining quadratic.
/// The reaching function is I&I-BSMC's own `Q1 tanh(s/w) + Q2 s` with its argument scaled by
/// K'/K (K = Q1/w + Q2 = 3.4), so it keeps Q1's amplitude and the switching:linear split and
/// gets slope K': `Q = Q1`, `k = Q2 K'/K`, `w' = w K/K'`. The attitude loop, which I&I does
/// not switch, takes the same numbers in rad/s and rad/s² (per unit inertia).
pub fn tuned_qism(ii: &IiBsmcGains, inertia: &[f64; 3]) -> QismGains {
    let p = &ii.position;
    let split = |t: Cubic, lambda: f64, i: usize| {
        let k_reach = -t
            .real_roots()
            .into_iter()
            .min_by(|a, b| (a + lambda).abs().total_cmp(&(b + lambda).abs()))
            .expect("a cubic has a real root");
        let k_ii = p.q1[i] / p.boundary_layer + p.q2[i];
        (
            t.a2 - k_reach,
            t.a0 / k_reach,
            p.q1[i],
            p.q2[i] * k_reach / k_ii,
            p.boundary_layer * k_ii / k_reach,
        )
    };
    let pos_t = position_targets(p);
    let att_t = attitude_targets(&ii.attitude, inertia);
    let pos: [_; 3] = std::array::from_fn(|i| split(pos_t[i], p.lambda[i], i));
    let att: [_; 3] = std::array::from_fn(|i| split(att_t[i], ii.attitude.lambda[i], i));
    QismGains {
        position_slope: pos.map(|x| x.0),
        position_integral: pos.map(|x| x.1),
        position_switch: pos.map(|x| x.2),
        position_linear: pos.map(|x| x.3),
        position_boundary_layer: pos.map(|x| x.4),
        attitude_slope: att.map(|x| x.0),
        attitude_integral: att.map(|x| x.1),
        attitude_switch: att.map(|x| x.2),
        attitude_linear: att.map(|x| x.3),
        attitude_boundary_layer: att.map(|x| x.4),
    }
}

/// RABC: about hover ρ̂ = 0 and `ρ̂ tanh(z2/w)` has no first-order term, so the loop is
/// `s³ + (c1 + c2) s² + (1 + c1 c2 + η) s + η c1` (the 1 is backstepping's cross term −e).
///
/// Matching `t` gives `c2 = a2 − c1`, `η = a0/c1` and `c1³ − a2 c1² + (a1 − 1) c1 − a0 = 0`.
/// Its n0 is η; of the roots in (0, a2) take the one with η nearest I&I-BSMC's n0
/// ([`position_numerators`]). Position: the only root, c1 = 3.1203. Roll/pitch: c1 = 12.53
/// (η = 32.8 against n0 = 45) of {1.0027, 12.53, 32.72}; c1 = 1.0027 would match the poles too
/// but give η = 410, and an attitude loop that follows q_d through its slow mode (−1): the full
/// loop diverges with it.
/// Bound: `η_ρ = λ` (I&I's adaptation rate), `w` = I&I's boundary layer, `σ = w/Q1` (ρ̂ then
/// settles at I&I's switching amplitude Q1 while |z2| = w).
pub fn tuned_rabc(ii: &IiBsmcGains, inertia: &[f64; 3]) -> RabcGains {
    let solve = |t: Cubic, n0: f64| {
        let c1 = Cubic {
            a2: -t.a2,
            a1: t.a1 - 1.0,
            a0: -t.a0,
        }
        .real_roots()
        .into_iter()
        .filter(|&c| c > 0.0 && c < t.a2)
        .min_by(|a, b| (t.a0 / a - n0).abs().total_cmp(&(t.a0 / b - n0).abs()))
        .expect("the target is realisable by backstepping (a2(a1 − 1) > a0)");
        (c1, t.a2 - c1, t.a0 / c1)
    };
    let p = &ii.position;
    let (pt, pn) = (position_targets(p), position_numerators(p));
    let (at, an) = (
        attitude_targets(&ii.attitude, inertia),
        attitude_numerators(&ii.attitude, inertia),
    );
    let pos: [_; 3] = std::array::from_fn(|i| solve(pt[i], pn[i]));
    let att: [_; 3] = std::array::from_fn(|i| solve(at[i], an[i]));
    RabcGains {
        position_c1: pos.map(|x| x.0),
        position_c2: pos.map(|x| x.1),
        position_adaptation: pos.map(|x| x.2),
        position_bound_adaptation: p.lambda,
        attitude_c1: att.map(|x| x.0),
        attitude_c2: att.map(|x| x.1),
        attitude_adaptation: att.map(|x| x.2),
        attitude_bound_adaptation: ii.attitude.lambda,
        leakage: p.q1.map(|q1| p.boundary_layer / q1),
        boundary_layer: [p.boundary_layer; 3],
    }
}

/// Geometric: about hover, `e_R ≈ θ` and the loops are `s³ + kv s² + kx s + ki` and
/// `s³ + kΩ s² + kR s + kI`, the general cubic: the match is exact and direct.
pub fn tuned_geometric(ii: &IiBsmcGains, inertia: &[f64; 3]) -> GeometricGains {
    let pos = position_targets(&ii.position);
    let att = attitude_targets(&ii.attitude, inertia);
    GeometricGains {
        kx: pos.map(|t| t.a1),
        kv: pos.map(|t| t.a2),
        ki: pos.map(|t| t.a0),
        kr: att.map(|t| t.a1),
        kw: att.map(|t| t.a2),
        ki_r: att.map(|t| t.a0),
    }
}

/// Table I: the I&I-BSMC gains and the inertia the rule starts from.
pub fn table_i() -> (IiBsmcGains, [f64; 3]) {
    (IiBsmcGains::default(), Vehicle::default().inertia_kgm2)
}

#[cfg(test)]
mod tests {
    use serde::Serialize;
    use skyloop_types::Validate;

    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * (1.0 + b.abs())
    }

    fn cubic_close(a: &Cubic, b: &Cubic) -> bool {
        close(a.a2, b.a2) && close(a.a1, b.a1) && close(a.a0, b.a0)
    }

    /// The Defaults are the rule applied to Table I, written out; they cannot drift apart.
    #[test]
    fn defaults_are_the_tuned_values_of_table_i() {
        let (ii, j) = table_i();
        // Compare through serde so that every field, present and future, is covered.
        fn fields<T: Serialize>(t: &T) -> Vec<(String, f64)> {
            let v: toml::Table = toml::from_str(&toml::to_string(t).unwrap()).unwrap();
            let mut out = Vec::new();
            for (k, x) in v {
                match x {
                    toml::Value::Array(a) => out.extend(
                        a.iter()
                            .enumerate()
                            .map(|(i, y)| (format!("{k}[{i}]"), y.as_float().unwrap())),
                    ),
                    toml::Value::Float(f) => out.push((k, f)),
                    toml::Value::Boolean(b) => out.push((k, b as u8 as f64)),
                    other => panic!("{k}: unexpected {other:?}"),
                }
            }
            out
        }
        fn same<T: Serialize>(name: &str, default: &T, tuned: &T) {
            for ((k, d), (_, t)) in fields(default).into_iter().zip(fields(tuned)) {
                assert!(close(d, t), "{name}.{k}: Default {d} != tuned {t}");
            }
        }
        same("pid", &PidGains::default(), &tuned_pid(&ii, &j));
        same("qism", &QismGains::default(), &tuned_qism(&ii, &j));
        same("rabc", &RabcGains::default(), &tuned_rabc(&ii, &j));
        same(
            "geometric",
            &GeometricGains::default(),
            &tuned_geometric(&ii, &j),
        );
    }

    /// The lead's closed form, and Table I's numbers.
    #[test]
    fn equivalent_pid_of_table_i() {
        let g = IiPositionGains::default();
        let (l, r, y, k) = (1.2, 0.1, 1.2, 1.6 / 0.5 + 0.2);
        let p = iibsmc_equivalent_pid(&g);
        assert!(close(p.kd[0], l + y - r + k) && close(p.kd[0], 5.7));
        assert!(
            close(p.kp[0], l * r + 1.0 + y * r + k * (r + y) + l * (y + k))
                && close(p.kp[0], 11.18)
        );
        assert!(close(p.ki[0], l * (1.0 + y * r + k * (r + y))) && close(p.ki[0], 6.648));
        assert!(close(position_numerators(&g)[0], 5.52));
        // Corrected, eq 15 holds exactly, so the loop factors as (s + λ)(s² + c1 s + c0).
        let corrected = IiPositionGains {
            law: PositionForm::Corrected,
            ..g
        };
        let t = position_targets(&corrected)[0];
        assert!(t.eval(-l).abs() < 1e-12, "{t:?}");
    }

    /// docs/paper-notes.md (h): the estimator pole −λ_R times the backstepping pair, ωn ≈ 20 (roll, pitch)
    /// and 15.5 (yaw).
    #[test]
    fn attitude_target_of_table_i() {
        let (ii, j) = table_i();
        for (i, wn) in [(0, 20.28), (1, 20.28), (2, 15.46)] {
            let t = attitude_targets(&ii.attitude, &j)[i];
            assert!(t.eval(-1.0).abs() < 1e-9);
            let b0 = t.a0 / ii.attitude.lambda[i];
            assert!(
                (b0.sqrt() - wn).abs() < 0.01,
                "axis {i}: ωn = {}",
                b0.sqrt()
            );
        }
        assert_eq!(attitude_numerators(&ii.attitude, &j), [45.0, 45.0, 33.0]);
    }

    /// Each baseline's linearised loop, written from its gains, is the target (PID position:
    /// the documented nearest one).
    #[test]
    fn tuned_loops_have_the_target_polynomials() {
        let (ii, j) = table_i();
        let (pt, at) = (
            position_targets(&ii.position),
            attitude_targets(&ii.attitude, &j),
        );
        let (pid, qism, rabc, geo) = (
            tuned_pid(&ii, &j),
            tuned_qism(&ii, &j),
            tuned_rabc(&ii, &j),
            tuned_geometric(&ii, &j),
        );
        let cascade_loop = |k: f64, kvp: f64, kvi: f64| Cubic {
            a2: kvp,
            a1: kvp * k + kvi,
            a0: kvi * k,
        };
        let sliding_loop = |c1: f64, c0: f64, reach: f64| Cubic {
            a2: c1 + reach,
            a1: c0 + reach * c1,
            a0: reach * c0,
        };
        let backstepping_loop = |c1: f64, c2: f64, eta: f64| Cubic {
            a2: c1 + c2,
            a1: 1.0 + c1 * c2 + eta,
            a0: eta * c1,
        };
        for i in 0..3 {
            let (p, a) = (pt[i], at[i]);
            // PID position: same a2 and a0, a1 raised to 2√(a2 a0) because a1 < 2√(a2 a0).
            assert!(p.a1 < 2.0 * (p.a2 * p.a0).sqrt());
            let pid_pos = cascade_loop(pid.position_p[i], pid.velocity_p[i], pid.velocity_i[i]);
            assert!(
                cubic_close(
                    &pid_pos,
                    &Cubic {
                        a1: 2.0 * (p.a2 * p.a0).sqrt(),
                        ..p
                    }
                ),
                "{pid_pos:?}"
            );
            assert!(cubic_close(
                &cascade_loop(pid.attitude_p[i], pid.rate_p[i], pid.rate_i[i]),
                &a
            ));
            let reach = |q: f64, k: f64, w: f64| q / w + k;
            let q_pos = sliding_loop(
                qism.position_slope[i],
                qism.position_integral[i],
                reach(
                    qism.position_switch[i],
                    qism.position_linear[i],
                    qism.position_boundary_layer[i],
                ),
            );
            assert!(cubic_close(&q_pos, &p), "{q_pos:?}");
            let q_att = sliding_loop(
                qism.attitude_slope[i],
                qism.attitude_integral[i],
                reach(
                    qism.attitude_switch[i],
                    qism.attitude_linear[i],
                    qism.attitude_boundary_layer[i],
                ),
            );
            assert!(cubic_close(&q_att, &a), "{q_att:?}");
            assert!(cubic_close(
                &backstepping_loop(
                    rabc.position_c1[i],
                    rabc.position_c2[i],
                    rabc.position_adaptation[i]
                ),
                &p
            ));
            assert!(cubic_close(
                &backstepping_loop(
                    rabc.attitude_c1[i],
                    rabc.attitude_c2[i],
                    rabc.attitude_adaptation[i]
                ),
                &a
            ));
            assert!(cubic_close(
                &Cubic {
                    a2: geo.kv[i],
                    a1: geo.kx[i],
                    a0: geo.ki[i]
                },
                &p
            ));
            assert!(cubic_close(
                &Cubic {
                    a2: geo.kw[i],
                    a1: geo.kr[i],
                    a0: geo.ki_r[i]
                },
                &a
            ));
        }
        // Every gain of the sub-rules is positive (a realisable, stable design).
        assert!(
            rabc.position_c2
                .iter()
                .chain(&rabc.attitude_c2)
                .all(|&c| c > 0.0)
        );
        assert!(
            qism.position_slope
                .iter()
                .chain(&qism.position_integral)
                .all(|&c| c > 0.0)
        );
    }

    #[test]
    fn cubic_roots() {
        // (s + 1)(s + 2)(s + 3) = s³ + 6 s² + 11 s + 6
        let r = Cubic {
            a2: 6.0,
            a1: 11.0,
            a0: 6.0,
        }
        .real_roots();
        assert!(
            r.len() == 3
                && (r[0] + 3.0).abs() < 1e-14
                && (r[1] + 2.0).abs() < 1e-14
                && (r[2] + 1.0).abs() < 1e-14,
            "{r:?}"
        );
        // (s + 1)(s² + 2s + 5): one real root.
        let r = Cubic {
            a2: 3.0,
            a1: 7.0,
            a0: 5.0,
        }
        .real_roots();
        assert!(r.len() == 1 && (r[0] + 1.0).abs() < 1e-14, "{r:?}");
    }

    #[test]
    fn validation_and_serde() {
        assert!(PidGains::default().validate("controllers.pid").is_ok());
        assert!(QismGains::default().validate("q").is_ok());
        assert!(RabcGains::default().validate("r").is_ok());
        assert!(GeometricGains::default().validate("g").is_ok());
        let bad = QismGains {
            position_boundary_layer: [0.5, 0.0, 0.5],
            ..Default::default()
        };
        assert!(
            bad.validate("q")
                .unwrap_err()
                .to_string()
                .contains("q.position_boundary_layer")
        );
        let bad = RabcGains {
            attitude_c2: [1.0, -1.0, 1.0],
            ..Default::default()
        };
        assert!(bad.validate("r").is_err());
        let bad = GeometricGains {
            kx: [f64::NAN; 3],
            ..Default::default()
        };
        assert!(bad.validate("g").is_err());
        // Missing fields take their defaults; unknown fields are refused.
        let p: PidGains = toml::from_str("rate_d = [0.1, 0.1, 0.1]").unwrap();
        assert_eq!(
            PidGains {
                rate_d: [0.1; 3],
                ..Default::default()
            },
            p
        );
        assert!(toml::from_str::<RabcGains>("sigma = 1.0").is_err());
    }
}
