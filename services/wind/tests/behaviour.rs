//! The contract the runner relies on: seeding, switch-on, mean wind, disabling, axes.

mod common;

use common::*;
use nalgebra::Vector3;
use skyloop_types::WindParams;
use skyloop_wind::{Axis, Dryden, WindSample};

const DT: f64 = 0.001;

fn bits(s: &WindSample) -> [u64; 6] {
    let (v, g) = (s.velocity, s.gust);
    [v.x, v.y, v.z, g.x, g.y, g.z].map(f64::to_bits)
}

#[test]
fn same_seed_same_bits_other_seed_other_wind() {
    let p = WindParams {
        on_at_s: 0.0,
        ..WindParams::default()
    };
    let (mut a, mut b, mut c) = (
        Dryden::new(&p, DT, 2.0, 42),
        Dryden::new(&p, DT, 2.0, 42),
        Dryden::new(&p, DT, 2.0, 43),
    );
    let mut differs = 0;
    for _ in 0..100_000 {
        let (sa, sb, sc) = (a.step(), b.step(), c.step());
        assert_eq!(bits(&sa), bits(&sb));
        differs += (sa.gust - sc.gust).iter().filter(|d| **d != 0.0).count();
    }
    assert_eq!(
        differs, 300_000,
        "another seed must give another wind at every tick"
    );
    // A clone continues the same stream (the runner may snapshot a generator).
    let mut d = a.clone();
    for _ in 0..1000 {
        assert_eq!(bits(&a.step()), bits(&d.step()));
    }
}

#[test]
fn zero_before_switch_on_then_mean_plus_gust() {
    let p = WindParams::default(); // on at 15 s
    let mut w = Dryden::new(&p, DT, 2.0, 1);
    for k in 0..15_000 {
        assert_eq!(w.tick(), k);
        assert_eq!(
            w.step(),
            WindSample::default(),
            "tick {k} is before on_at_s"
        );
    }
    let mean = Vector3::from(p.mean_mps);
    for _ in 0..10_000 {
        let s = w.step();
        assert!(s.gust.iter().all(|g| *g != 0.0));
        assert_eq!(s.velocity, mean + s.gust);
    }
}

/// The gust stream starts at switch-on: it is the same stream whenever that is, so moving
/// on_at_s shifts the turbulence in time without changing it.
#[test]
fn switch_on_time_shifts_the_same_stream() {
    let at0 = WindParams {
        on_at_s: 0.0,
        ..WindParams::default()
    };
    let at15 = WindParams::default();
    let mut a = Dryden::new(&at0, DT, 2.0, 9);
    let mut b = Dryden::new(&at15, DT, 2.0, 9);
    for _ in 0..15_000 {
        b.step();
    }
    for _ in 0..1000 {
        assert_eq!(bits(&a.step()), bits(&b.step()));
    }
}

#[test]
fn disabled_is_zero_forever() {
    let p = WindParams {
        enabled: false,
        on_at_s: 0.0,
        ..WindParams::default()
    };
    let mut w = Dryden::new(&p, DT, 2.0, 1);
    for _ in 0..20_000 {
        assert_eq!(w.step(), WindSample::default());
    }
}

#[test]
fn no_turbulence_leaves_the_mean() {
    let p = WindParams {
        on_at_s: 0.0,
        w20_kt: 0.0,
        mean_mps: [1.0, -2.0, 0.5],
        ..WindParams::default()
    };
    let mut w = Dryden::new(&p, DT, 2.0, 1);
    for _ in 0..1000 {
        let s = w.step();
        assert_eq!(s.gust, Vector3::zeros());
        assert_eq!(s.velocity, Vector3::new(1.0, -2.0, 0.5));
    }
}

#[test]
fn calm_hover_uses_the_airspeed_floor() {
    let p = WindParams {
        on_at_s: 0.0,
        mean_mps: [0.0; 3],
        ..WindParams::default()
    };
    let mut w = Dryden::new(&p, DT, 2.0, 1);
    assert_eq!(w.scales().airspeed_mps, 1.0);
    assert!((0..10_000).all(|_| w.step().gust.iter().all(|g| g.is_finite())));
}

/// u along the horizontal mean wind, v across it, w up: told apart by their correlation at
/// lag τ (e^{−1} = 0.37 for u, e^{−1}/2 = 0.18 for v, w) and their σ (σ_w ≈ σ_u / 2 at 10 ft).
#[test]
fn components_lie_along_the_mean_wind() {
    let p = WindParams {
        on_at_s: 0.0,
        mean_mps: [-3.0, 4.0, 1.0],
        ..WindParams::default()
    };
    let dt = 0.15;
    let n = 1 << 21;
    let s = generate(&p, dt, 2.0, 3, n);
    let e_u = Vector3::new(-0.6, 0.8, 0.0);
    assert!((s.scales.axes.column(0) - e_u).norm() < 1e-15);
    assert!((s.scales.axes.column(1) - Vector3::new(-0.8, -0.6, 0.0)).norm() < 1e-15);
    assert_eq!(s.scales.axes.column(2), Vector3::z());
    for (axis, form) in [
        (Axis::U, (-1f64).exp()),
        (Axis::V, 0.5 * (-1f64).exp()),
        (Axis::W, 0.5 * (-1f64).exp()),
    ] {
        let k = (s.scales.tau_s(axis) / dt).round() as i64;
        let got = sample_autocorrelation(&s.x[axis as usize], k as usize);
        let tol = Z * bartlett_var(&s.scales, axis, dt, k, n).sqrt();
        assert!(
            (got - rho(&s.scales, axis, dt, k)).abs() <= tol,
            "{axis:?}: r(τ) = {got}"
        );
        assert!((got - form).abs() < 0.02 + tol && tol < 0.05);
    }
    let var = |i: usize| s.x[i].iter().map(|v| v * v).sum::<f64>() / n as f64;
    assert!((var(2) / s.scales.sigma_mps[2].powi(2) - 1.0).abs() < 0.05);
    assert!((var(0) / s.scales.sigma_mps[0].powi(2) - 1.0).abs() < 0.1);
}
