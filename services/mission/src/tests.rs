use super::*;

fn params(trajectory: Trajectory) -> MissionParams {
    MissionParams {
        trajectory,
        ..MissionParams::default()
    }
}

/// Section V with the hover point away from C1 and a faster lap, so that the first leg's
/// departure from the hover point and larger derivatives are exercised too.
fn shifted(trajectory: Trajectory) -> MissionParams {
    MissionParams {
        trajectory,
        hover_position_m: [0.0, 0.5, 1.0],
        start_s: 3.0,
        leg_s: 4.0,
        radius_m: 1.5,
        period_s: 6.0,
        ..MissionParams::default()
    }
}

fn all_params() -> Vec<MissionParams> {
    use Trajectory::*;
    [Hover, Square, Circle, FigureEight]
        .into_iter()
        .flat_map(|t| [params(t), shifted(t)])
        .collect()
}

fn assert_close(a: Vector3<f64>, b: Vector3<f64>, tol: f64, what: &str) {
    assert!(
        (a - b).norm() <= tol,
        "{what}: {a:?} vs {b:?} (|Δ| = {:e} > {tol:e})",
        (a - b).norm()
    );
}

/// Continuity of p, v, a across `t0`: a function with |p⃛| ≤ `jerk` (and v, a bounded by
/// `vmax`, `amax`) changes by at most 2ε·bound between t0 − ε and t0 + ε, so a jump larger
/// than that is a discontinuity.
fn assert_c2_at(m: &Mission, t0: f64, vmax: f64, amax: f64, jerk: f64) {
    const EPS: f64 = 1e-6;
    const ROUND: f64 = 1e-12;
    let (lo, hi) = (m.reference(t0 - EPS), m.reference(t0 + EPS));
    assert_close(
        lo.p,
        hi.p,
        2.0 * EPS * vmax + ROUND,
        &format!("p at t = {t0}"),
    );
    assert_close(
        lo.v,
        hi.v,
        2.0 * EPS * amax + ROUND,
        &format!("v at t = {t0}"),
    );
    assert_close(
        lo.a,
        hi.a,
        2.0 * EPS * jerk + ROUND,
        &format!("a at t = {t0}"),
    );
}

/// Bounds on |v|, |a|, |p⃛| over [t0, t1], from one-sided differences on a grid (taken
/// ×1.5 for the grid's coarseness). A jump inside an interval would inflate them only by
/// jump/h, which the 2ε bound of [`assert_c2_at`] still catches since ε ≪ h.
fn sampled_bounds(m: &Mission, t0: f64, t1: f64) -> (f64, f64, f64) {
    const H: f64 = 1e-3;
    let n = ((t1 - t0) / H) as usize;
    let (mut vmax, mut amax, mut jerk) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut prev = m.reference(t0);
    for k in 1..=n {
        let r = m.reference(t0 + k as f64 * H);
        vmax = vmax.max(r.v.norm());
        amax = amax.max(r.a.norm());
        jerk = jerk.max((r.a - prev.a).norm() / H);
        prev = r;
    }
    (1.5 * vmax, 1.5 * amax, 1.5 * jerk)
}

/// v and a against central differences of p, at times that avoid the joins (where p⃛ jumps
/// and the second difference loses its O(h²) accuracy).
fn assert_derivatives_match_differences(m: &Mission, t0: f64, t1: f64) {
    let mut t = t0 + 0.37;
    while t < t1 {
        let r = m.reference(t);
        let h = 1e-5;
        let v_fd = (m.reference(t + h).p - m.reference(t - h).p) / (2.0 * h);
        assert_close(r.v, v_fd, 1e-8, &format!("v at t = {t}"));
        // h balances round-off (~4|p|·2⁻⁵²/h²) and truncation (~|p⁗|h²/12).
        let h = 2e-4;
        let a_fd = (m.reference(t + h).p - 2.0 * r.p + m.reference(t - h).p) / (h * h);
        assert_close(r.a, a_fd, 1e-6, &format!("a at t = {t}"));
        t += 0.713;
    }
}

// ---- every trajectory ----

#[test]
fn hovers_before_start() {
    for p in all_params() {
        let m = Mission::new(&p);
        let hover = Vector3::from(p.hover_position_m);
        for t in [0.0, 0.5 * p.start_s, p.start_s] {
            let r = m.reference(t);
            assert_eq!(
                (r.p, r.v, r.a),
                (hover, Vector3::zeros(), Vector3::zeros()),
                "{p:?} at {t}"
            );
            assert_eq!(r.yaw, p.yaw_rad);
        }
    }
}

#[test]
fn hover_holds_forever() {
    let p = params(Trajectory::Hover);
    let m = Mission::new(&p);
    for t in [31.0, 100.0, 1e6] {
        let r = m.reference(t);
        assert_eq!(
            (r.p, r.v, r.a),
            (
                Vector3::from(p.hover_position_m),
                Vector3::zeros(),
                Vector3::zeros()
            )
        );
    }
}

#[test]
fn derivatives_match_finite_differences() {
    for p in all_params() {
        let lap = if p.trajectory == Trajectory::Square {
            4.0 * p.leg_s
        } else {
            p.period_s
        };
        assert_derivatives_match_differences(&Mission::new(&p), 0.0, p.start_s + 2.5 * lap);
    }
}

// ---- the square ----

/// The paper's formula, verbatim (1-based i).
fn paper_square(p: &MissionParams, t: f64) -> Vector3<f64> {
    if t < p.start_s {
        return Vector3::from(p.hover_position_m);
    }
    let t_r = (t - p.start_s).rem_euclid(4.0 * p.leg_s);
    let i = (t_r / p.leg_s).floor() + 1.0;
    let tau = t_r / p.leg_s - i + 1.0;
    let c = |k: f64| Vector3::from(p.vertices_m[(k as usize - 1) % 4]);
    c(i) + (c(i + 1.0) - c(i)) * (10.0 * tau.powi(3) - 15.0 * tau.powi(4) + 6.0 * tau.powi(5))
}

#[test]
fn square_is_the_papers_formula() {
    let p = params(Trajectory::Square);
    let m = Mission::new(&p);
    for k in 0..2000 {
        let t = 0.0791 * k as f64;
        assert_close(
            m.reference(t).p,
            paper_square(&p, t),
            1e-12,
            &format!("t = {t}"),
        );
    }
}

#[test]
fn square_hits_vertices_at_multiples_of_leg() {
    for p in [params(Trajectory::Square), shifted(Trajectory::Square)] {
        let m = Mission::new(&p);
        for k in 1..=12 {
            let r = m.reference(p.start_s + k as f64 * p.leg_s);
            let c = Vector3::from(p.vertices_m[k % 4]);
            assert_close(r.p, c, 1e-12, &format!("vertex {k}"));
            assert_close(r.v, Vector3::zeros(), 1e-12, "v at a vertex");
            assert_close(r.a, Vector3::zeros(), 1e-12, "a at a vertex");
        }
    }
}

#[test]
fn square_is_periodic() {
    for p in [params(Trajectory::Square), shifted(Trajectory::Square)] {
        let m = Mission::new(&p);
        let lap = 4.0 * p.leg_s;
        // After the first leg (which departs from the hover point) the lap repeats.
        for k in 0..500 {
            let t = p.start_s + p.leg_s + 0.0173 * lap * k as f64;
            let (a, b) = (m.reference(t), m.reference(t + lap));
            assert_close(a.p, b.p, 1e-9, "p");
            assert_close(a.v, b.v, 1e-9, "v");
            assert_close(a.a, b.a, 1e-9, "a");
        }
    }
}

#[test]
fn square_is_c2_at_start_and_every_vertex() {
    for p in [params(Trajectory::Square), shifted(Trajectory::Square)] {
        let m = Mission::new(&p);
        let hover = Vector3::from(p.hover_position_m);
        let c = p.vertices_m.map(Vector3::from);
        let longest = (0..4)
            .map(|i| (c[(i + 1) % 4] - c[i]).norm())
            .fold((c[1] - hover).norm(), f64::max);
        // max |s′| = 15/8, max |s″| = 10/√3, max |s‴| = 60.
        let leg = p.leg_s;
        let (vmax, amax, jerk) = (
            longest * 1.875 / leg,
            longest * 5.774 / leg.powi(2),
            longest * 60.0 / leg.powi(3),
        );
        for k in 0..=12 {
            assert_c2_at(&m, p.start_s + k as f64 * leg, vmax, amax, jerk);
        }
    }
}

// ---- circle and figure-eight ----

#[test]
fn curves_are_c2_at_start_and_end_of_ramp() {
    for trajectory in [Trajectory::Circle, Trajectory::FigureEight] {
        for p in [params(trajectory), shifted(trajectory)] {
            let m = Mission::new(&p);
            let (vmax, amax, jerk) =
                sampled_bounds(&m, p.start_s - 1.0, p.start_s + 2.0 * p.period_s);
            assert!(jerk > 0.0);
            for t0 in [p.start_s, p.start_s + p.period_s] {
                assert_c2_at(&m, t0, vmax, amax, jerk);
            }
        }
    }
}

#[test]
fn curves_settle_on_the_curve_and_repeat() {
    for trajectory in [Trajectory::Circle, Trajectory::FigureEight] {
        for p in [params(trajectory), shifted(trajectory)] {
            let m = Mission::new(&p);
            let (c, r) = (Vector3::from(p.center_m), p.radius_m);
            for k in 0..200 {
                let t = p.start_s + p.period_s * (1.0 + 0.0377 * k as f64);
                let x = m.reference(t).p - c;
                assert!(x.z.abs() < 1e-12, "horizontal at the centre's altitude");
                let on_curve = match trajectory {
                    Trajectory::Circle => x.xy().norm() - r,
                    // Gerono: y = x cos φ with x = r sin φ, so r² y² = x² (r² − x²).
                    _ => r * r * x.y * x.y - x.x * x.x * (r * r - x.x * x.x),
                };
                assert!(
                    on_curve.abs() < 1e-9,
                    "{trajectory:?} off the curve at t = {t}: {on_curve}"
                );
                let later = m.reference(t + p.period_s);
                assert_close(m.reference(t).p, later.p, 1e-9, "periodic p");
                assert_close(m.reference(t).v, later.v, 1e-9, "periodic v");
            }
            // Full speed after the ramp: circle |v| = r ω.
            if trajectory == Trajectory::Circle {
                let v = m.reference(p.start_s + 1.5 * p.period_s).v.norm();
                assert!((v - r * TAU / p.period_s).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn default_circle_starts_nearest_the_hover_point() {
    // Hover (1, −1, 2), centre (3, 1, 3), r = 2: the nearest circle point is at −135°.
    let m = Mission::new(&params(Trajectory::Circle));
    let Path::Curve { phase0, offset, .. } = m.path else {
        panic!()
    };
    assert!((phase0 - 1.25 * std::f64::consts::PI).abs() < TAU / 3600.0);
    let s = 2.0 - 2.0_f64.sqrt();
    assert_close(offset, Vector3::new(-s, -s, -1.0), 1e-2, "offset");
}
