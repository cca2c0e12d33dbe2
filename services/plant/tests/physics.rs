//! Physics of the plant against closed-form solutions. Every tolerance is derived from the
//! integrator's error (semi-implicit Euler over `SUBSTEPS` substeps for positions and attitude,
//! explicit Euler per step for translational drag, explicit midpoint for the rotational
//! right-hand side) and is stated next to its assertion.

use nalgebra::{UnitQuaternion, Vector3};
use skyloop_plant::{Command, GyroScheme, Plant, PlantState, SUBSTEPS};
use skyloop_types::{Rotors, Vehicle};

const DT: f64 = 1e-3;

/// The paper's vehicle with every aerodynamic term off.
fn vacuum() -> Vehicle {
    Vehicle {
        drag_translational: [0.0; 3],
        drag_rotational: [0.0; 3],
        center_of_pressure_m: 0.0,
        ..Vehicle::default()
    }
}

fn hover_thrust(v: &Vehicle) -> Command {
    Command {
        thrust: v.mass_kg * v.gravity_mps2,
        torque: Vector3::zeros(),
    }
}

fn run(plant: &mut Plant, cmd: &Command, wind: &Vector3<f64>, seconds: f64) {
    for _ in 0..(seconds / plant.dt()).round() as usize {
        plant.step(cmd, wind);
    }
}

#[test]
fn free_fall_matches_the_parabola() {
    let veh = vacuum();
    let g = veh.gravity_mps2;
    let p0 = Vector3::new(1.0, -2.0, 100.0);
    let mut plant = Plant::new(&veh, &PlantState::at_rest(p0), DT).unwrap();
    let mut t = 0.0;
    for k in 1..=2000 {
        plant.step(&Command::default(), &Vector3::zeros());
        t = k as f64 * DT;
        let s = plant.state();
        // Constant acceleration: semi-implicit Euler gets v exactly (up to rounding) and runs
        // ahead in position by ½ g h t for substep h ≤ dt.
        assert!(
            (s.v - Vector3::new(0.0, 0.0, -g * t)).norm() <= 1e-12 * g * t,
            "t={t}: v={}",
            s.v
        );
        let exact = p0 - Vector3::new(0.0, 0.0, 0.5 * g * t * t);
        let err = (s.p - exact).norm();
        assert!(
            err <= 0.5 * g * DT * t + 1e-12,
            "t={t}: |p - p_exact| = {err}"
        );
        assert!(s.omega.norm() == 0.0 && s.q.angle() == 0.0 && !s.on_ground);
    }
    // And the error is the one predicted for rapier's substep, not merely below the bound.
    let err = p0.z - 0.5 * g * t * t - plant.state().p.z;
    let h = DT / SUBSTEPS as f64;
    assert!(
        (err - 0.5 * g * h * t).abs() < 1e-9,
        "{err} vs {}",
        0.5 * g * h * t
    );
}

#[test]
fn hover_holds_still_for_ten_seconds() {
    // U_T = m g, level, still air: every force cancels, so only rounding moves the vehicle.
    // Rounding of m g/m − g is ≤ 2ε g per substep, hence |Δp| ≤ ε g T² ≈ 2e-13 m after 10 s.
    for rotors in [false, true] {
        let mut veh = Vehicle::default();
        veh.rotors.enabled = rotors;
        let p0 = Vector3::new(1.0, -1.0, 2.0);
        let mut plant = Plant::new(&veh, &PlantState::at_rest(p0), DT).unwrap();
        run(&mut plant, &hover_thrust(&veh), &Vector3::zeros(), 10.0);
        let s = plant.state();
        assert!(
            (s.p - p0).norm() < 1e-9,
            "rotors={rotors}: drifted {}",
            (s.p - p0).norm()
        );
        assert!(s.v.norm() < 1e-10 && s.omega.norm() < 1e-12 && s.q.angle() < 1e-12);
        if rotors {
            let f = plant.rotor_thrusts().unwrap();
            assert!(
                f.iter()
                    .all(|f| (f - veh.mass_kg * veh.gravity_mps2 / 4.0).abs() < 1e-12)
            );
        }
    }
}

#[test]
fn drag_brings_the_vehicle_to_the_wind_speed() {
    // m v̇ = −K_dT (v − w) horizontally, thrust balancing weight: v = w + (v0 − w) e^{−K t/m}.
    // The centre of pressure is put at the CoM so that the wind does not tip the vehicle.
    let veh = Vehicle {
        center_of_pressure_m: 0.0,
        ..Vehicle::default()
    };
    let wind = Vector3::new(3.0, -2.0, 0.0);
    let m = veh.mass_kg;
    let k = Vector3::from(veh.drag_translational);
    let mut plant =
        Plant::new(&veh, &PlantState::at_rest(Vector3::new(0.0, 0.0, 5.0)), DT).unwrap();
    for n in 1..=30_000 {
        plant.step(&hover_thrust(&veh), &wind);
        let t = n as f64 * DT;
        let v = plant.state().v;
        for i in 0..2 {
            let lambda = k[i] / m;
            let exact = wind[i] * (1.0 - (-lambda * t).exp());
            // Drag is sampled once per step (explicit Euler, rate λ): the global error is
            // ½ h λ² t e^{−λt} |w| ≤ ½ h λ |w| / e.
            let bound = 0.5 * DT * lambda * wind[i].abs() / std::f64::consts::E;
            assert!(
                (v[i] - exact).abs() <= bound * 1.01,
                "t={t} axis {i}: {} vs {exact}",
                v[i]
            );
        }
        assert!(v.z.abs() < 1e-12);
    }
    // 30 s ≈ 11.5 time constants: the residual is w e^{−11.5} ≈ 3e-5 of the wind.
    let v = plant.state().v;
    assert!((v - wind).norm() < 1e-4 * wind.norm(), "{v}");
}

/// Kinetic energy ½ ωᵀJω and world angular momentum R J ω.
fn energy_momentum(s: &PlantState, j: &Vector3<f64>) -> (f64, Vector3<f64>) {
    let l_body = j.component_mul(&s.omega);
    (0.5 * s.omega.dot(&l_body), s.q * l_body)
}

/// Largest relative errors in energy and world momentum of a torque-free tumble over `t_end`.
fn tumble(j: [f64; 3], w0: Vector3<f64>, dt: f64, t_end: f64, scheme: GyroScheme) -> (f64, f64) {
    let veh = Vehicle {
        inertia_kgm2: j,
        ..vacuum()
    };
    let jv = Vector3::from(j);
    // High enough to fall freely for the whole run; gravity does not couple to the attitude.
    let init = PlantState {
        q: UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3),
        omega: w0,
        ..PlantState::at_rest(Vector3::new(0.0, 0.0, 1.0e4))
    };
    let mut plant = Plant::with_gyro_scheme(&veh, &init, dt, scheme).unwrap();
    let (e0, l0) = energy_momentum(&plant.state(), &jv);
    let (mut de, mut dl) = (0.0f64, 0.0f64);
    for _ in 0..(t_end / dt).round() as usize {
        plant.step(&Command::default(), &Vector3::zeros());
        let (e, l) = energy_momentum(&plant.state(), &jv);
        de = de.max((e - e0).abs() / e0);
        dl = dl.max((l - l0).norm() / l0.norm());
    }
    (de, dl)
}

/// Tolerances for a torque-free tumble, from the integration order:
/// - energy: the rotational right-hand side is explicit midpoint (local error O(h³)), so the
///   relative energy error after T scales as (hΩ)² ΩT, Ω = |J⁻¹(ω×Jω)|/|ω| the rate at which ω
///   turns in the body; it must stay below that with a unit constant (a first-order scheme's
///   error, hΩ·ΩT, is (hΩ)⁻¹ ≈ 750 times larger), and the convergence ratio checks the order;
/// - momentum: rapier advances the attitude with the end-of-substep ω, so the attitude lags the
///   exact one by (h_s/2)(ω(t) − ω(0)) in the world (bounded, not drifting; the rotational twin
///   of the free-fall offset), which turns L by at most (h_s/2)·2 max|ω|, h_s = h/SUBSTEPS.
fn tumble_bounds(j: [f64; 3], w0: Vector3<f64>, dt: f64, t_end: f64) -> (f64, f64) {
    let jv = Vector3::from(j);
    let omega = (w0.cross(&jv.component_mul(&w0))).component_div(&jv).norm() / w0.norm();
    let energy = (dt * omega).powi(2) * omega * t_end;
    // |ω| is largest when all of the energy is about the axis of least inertia.
    let e0 = 0.5 * w0.dot(&jv.component_mul(&w0));
    let w_max = (2.0 * e0 / jv.min()).sqrt();
    let momentum = dt / SUBSTEPS as f64 * w_max;
    (energy, momentum)
}

#[test]
fn torque_free_tumble_conserves_energy_and_momentum() {
    let w0 = Vector3::new(2.0, -1.0, 3.0);
    // Table I (axisymmetric: ω precesses about body z) and a fully asymmetric body.
    for j in [[0.0075, 0.0075, 0.013], [0.0075, 0.010, 0.013]] {
        let (de, dl) = tumble(j, w0, DT, 5.0, GyroScheme::Midpoint);
        let (be, bl) = tumble_bounds(j, w0, DT, 5.0);
        println!(
            "J={j:?}: |ΔE|/E = {de:.2e} (bound {be:.2e}), |ΔL|/|L| = {dl:.2e} (bound {bl:.2e})"
        );
        assert!(de <= be, "energy {de:e} > {be:e}");
        assert!(dl <= bl, "momentum {dl:e} > {bl:e}");
        // Second order: halving the step divides the energy error by about four (≥ 3 allows
        // for the error's sign changes); a first-order scheme would only halve it.
        let (de2, _) = tumble(j, w0, DT / 2.0, 5.0, GyroScheme::Midpoint);
        assert!(
            de / de2 >= 3.0,
            "energy error ratio {} for a halved step",
            de / de2
        );
    }
}

#[test]
fn rapier_gyroscopic_correction_alone_is_first_order() {
    // The finding that made the plant do the rotational right-hand side itself: rapier's own
    // correction (explicit Euler on L plus a norm rescale) conserves |L| but its energy error
    // halves, not quarters, with the step, and at 1 kHz is far above the second-order bound.
    let j = [0.0075, 0.0075, 0.013];
    let w0 = Vector3::new(2.0, -1.0, 3.0);
    let (de, _) = tumble(j, w0, DT, 5.0, GyroScheme::Rapier);
    let (de2, _) = tumble(j, w0, DT / 2.0, 5.0, GyroScheme::Rapier);
    let (be, _) = tumble_bounds(j, w0, DT, 5.0);
    println!(
        "rapier's correction: |ΔE|/E = {de:.2e} at 1 kHz, {de2:.2e} at 2 kHz (bound {be:.2e})"
    );
    assert!(de > 10.0 * be && (1.8..2.2).contains(&(de / de2)));
    // And without any gyroscopic term the momentum is plainly wrong: the test can fail.
    let (_, dl) = tumble(j, w0, DT, 5.0, GyroScheme::None);
    assert!(dl > 0.1, "{dl}");
}

#[test]
fn body_torque_gives_the_euler_angular_acceleration() {
    // From rest, ω̇(0) = J⁻¹Γ in the body frame, whatever the attitude. Over one step the
    // gyroscopic term (∝ |ω|² ≤ (h|α|)²) and the turn of the body within it (h|ω| ≤ h²|α|)
    // perturb hα by a relative O(h²|α|).
    let veh = vacuum();
    let j = Vector3::from(veh.inertia_kgm2);
    let gamma = Vector3::new(0.01, -0.02, 0.005);
    let alpha = gamma.component_div(&j);
    for q in [
        UnitQuaternion::identity(),
        UnitQuaternion::from_euler_angles(0.5, -0.3, 2.0),
    ] {
        let init = PlantState {
            q,
            ..PlantState::at_rest(Vector3::new(0.0, 0.0, 10.0))
        };
        let mut plant = Plant::new(&veh, &init, DT).unwrap();
        plant.step(
            &Command {
                thrust: 0.0,
                torque: gamma,
            },
            &Vector3::zeros(),
        );
        let measured = plant.state().omega / DT;
        let rel = (measured - alpha).norm() / alpha.norm();
        assert!(
            rel <= DT * DT * alpha.norm(),
            "{measured} vs {alpha}: {rel:e}"
        );
    }
}

#[test]
fn rotational_drag_decays_a_principal_spin() {
    // Spin about body z alone: J3 ω̇ = −l K_dR ω, ω(t) = ω0 e^{−λt}, λ = l K_dR / J3.
    // Explicit midpoint: local error (hλ)³/6, so relative error ≤ λT (hλ)²/6 after T.
    let veh = Vehicle {
        center_of_pressure_m: 0.0,
        ..Vehicle::default()
    };
    let lambda = veh.drag_radius_m * veh.drag_rotational[2] / veh.inertia_kgm2[2];
    let init = PlantState {
        omega: Vector3::new(0.0, 0.0, 5.0),
        ..PlantState::at_rest(Vector3::new(0.0, 0.0, 1.0e3))
    };
    let mut plant = Plant::new(&veh, &init, DT).unwrap();
    run(&mut plant, &Command::default(), &Vector3::zeros(), 5.0);
    let w = plant.state().omega;
    let exact = 5.0 * (-lambda * 5.0).exp();
    let rel = (w.z - exact).abs() / exact;
    let bound = lambda * 5.0 * (DT * lambda).powi(2) / 6.0;
    assert!(
        rel <= 2.0 * bound + 1e-14,
        "{} vs {exact}: {rel:e} > {bound:e}",
        w.z
    );
    assert!(w.xy().norm() < 1e-12);
}

#[test]
fn wind_torque_acts_at_the_centre_of_pressure() {
    // Level, at rest, wind along +x: F_aero = K_dT w pushes the centre of pressure (h above the
    // CoM) downwind, d_R = (h e3) × F_aero = (0, h K_x w, 0): the nose pitches down (+y).
    let veh = Vehicle {
        drag_rotational: [0.0; 3],
        ..Vehicle::default()
    };
    let j = Vector3::from(veh.inertia_kgm2);
    let wind = Vector3::new(4.0, 0.0, 0.0);
    let d_r = Vector3::new(
        0.0,
        veh.center_of_pressure_m * veh.drag_translational[0] * wind.x,
        0.0,
    );
    let alpha = d_r.component_div(&j);
    let mut plant =
        Plant::new(&veh, &PlantState::at_rest(Vector3::new(0.0, 0.0, 10.0)), DT).unwrap();
    plant.step(&hover_thrust(&veh), &wind);
    let measured = plant.state().omega / DT;
    assert!(
        (measured - alpha).norm() <= DT * DT * alpha.norm().powi(2),
        "{measured} vs {alpha}"
    );
    // And the body is pushed downwind at K w / m, plus the tilt of the thrust at the mid-step
    // attitude (¼ h² |α| rad, the vehicle has started to pitch) times g.
    let a = plant.state().v / DT;
    let expect = veh.drag_translational[0] * wind.x / veh.mass_kg;
    let tilt = 0.25 * DT * DT * alpha.norm();
    assert!(
        (a.x - expect).abs() <= 1.01 * veh.gravity_mps2 * tilt,
        "{} vs {expect}",
        a.x
    );
    assert!(a.y.abs() < 1e-12);
}

#[test]
fn thrust_acts_along_body_z() {
    // Tilted 30° in roll: a(0) = (U_T/m) R e3 − g e3.
    let veh = vacuum();
    let q = UnitQuaternion::from_euler_angles(std::f64::consts::FRAC_PI_6, 0.0, 0.7);
    let init = PlantState {
        q,
        ..PlantState::at_rest(Vector3::new(0.0, 0.0, 10.0))
    };
    let mut plant = Plant::new(&veh, &init, DT).unwrap();
    let thrust = 10.0;
    plant.step(
        &Command {
            thrust,
            torque: Vector3::zeros(),
        },
        &Vector3::zeros(),
    );
    let a = plant.state().v / DT;
    let expect =
        q * Vector3::z() * (thrust / veh.mass_kg) - Vector3::new(0.0, 0.0, veh.gravity_mps2);
    assert!((a - expect).norm() < 1e-9, "{a} vs {expect}");
}

#[test]
fn thrust_follows_the_turning_body() {
    // Spinning about body x (a principal axis, so ω stays constant) at ω with thrust U: the body
    // z axis is (0, −sin ωt, cos ωt), hence v(t) = (U/m) (0, (cos ωt − 1)/ω, sin ωt / ω) − g t e3.
    // Thrust at the mid-step attitude is the midpoint rule: error (U/m) t (hω)²/24; rapier's
    // linearised attitude update turns by 2 atan(hω/2), a phase error t h² ω³/12 worth
    // (U/m)(2/ω) of velocity per radian. Thrust at the step-start attitude would be off by
    // (U/m) h, 0.015 m/s here.
    let veh = vacuum();
    let (u, w, t_end) = (10.0, 3.0, 2.0);
    let init = PlantState {
        omega: Vector3::new(w, 0.0, 0.0),
        ..PlantState::at_rest(Vector3::new(0.0, 0.0, 100.0))
    };
    let mut plant = Plant::new(&veh, &init, DT).unwrap();
    run(
        &mut plant,
        &Command {
            thrust: u,
            torque: Vector3::zeros(),
        },
        &Vector3::zeros(),
        t_end,
    );
    let a = u / veh.mass_kg;
    let exact = Vector3::new(
        0.0,
        a * ((w * t_end).cos() - 1.0) / w,
        a * (w * t_end).sin() / w - veh.gravity_mps2 * t_end,
    );
    let err = (plant.state().v - exact).norm();
    let bound =
        a * t_end * (DT * w).powi(2) / 24.0 + a * 2.0 / w * t_end * DT * DT * w.powi(3) / 12.0;
    println!("spinning thrust: |Δv| = {err:.2e} m/s (bound {bound:.2e})");
    assert!(err <= bound, "{err:e} > {bound:e}");
}

/// Heights of the lowest corner of the collision box.
fn lowest(s: &PlantState, half: &[f64; 3]) -> f64 {
    let r = s.q.to_rotation_matrix();
    s.p.z - (0..3).map(|j| r[(2, j)].abs() * half[j]).sum::<f64>()
}

#[test]
fn dropped_vehicle_lands_rests_and_takes_off() {
    let veh = Vehicle::default();
    let half = veh.collision_half_extents_m;
    let (m, g) = (veh.mass_kg, veh.gravity_mps2);
    // Level (a flat landing) and tilted 10° in roll and 5° in pitch (lands on a corner, tips flat).
    for q0 in [
        UnitQuaternion::identity(),
        UnitQuaternion::from_euler_angles(0.1745, 0.0873, 0.3),
    ] {
        let mut init = PlantState {
            q: q0,
            ..PlantState::at_rest(Vector3::zeros())
        };
        init.p.z = 0.5 - lowest(&init, &half); // lowest corner 0.5 m up
        let mut plant = Plant::new(&veh, &init, DT).unwrap();
        let e0 = m * g * init.p.z;
        let (mut deepest, mut touch_z, mut rebound) = (f64::MAX, None, 0.0f64);
        for _ in 0..3000 {
            plant.step(&Command::default(), &Vector3::zeros());
            let s = plant.state();
            deepest = deepest.min(lowest(&s, &half));
            if s.on_ground && touch_z.is_none() {
                touch_z = Some(s.p.z);
            }
            if let Some(z) = touch_z {
                rebound = rebound.max(s.p.z - z);
            }
            // No energy appears from the contact: kinetic + potential never exceed the start.
            let j = Vector3::from(veh.inertia_kgm2);
            let e = 0.5 * m * s.v.norm_squared()
                + 0.5 * s.omega.dot(&j.component_mul(&s.omega))
                + m * g * s.p.z;
            assert!(e <= e0 + 1e-9, "energy grew to {e} from {e0}");
        }
        let s = plant.state();
        let tilt = (s.q * Vector3::z()).angle(&Vector3::z());
        println!(
            "drop from tilt {:.3} rad: deepest {deepest:.2e} m, CoM rebound {rebound:.2e} m, rest z − half height {:.2e} m, tilt {tilt:.1e} rad",
            q0.angle(),
            s.p.z - half[2]
        );
        // Impact at √(2 g 0.5) ≈ 3.1 m/s: rapier's speculative contact stops it within a few mm.
        assert!(deepest > -3e-3, "penetrated {deepest} m");
        // Restitution 0: the centre of mass may not rise after the first touch (a corner may
        // lift a few mm as a tilted box pivots flat; that is rigid-body physics, not a bounce).
        assert!(rebound < 1e-3, "centre of mass rebounded {rebound} m");
        // At rest, flat on its face, at the half height (minus rapier's 1 mm allowed penetration).
        assert!(
            s.on_ground && s.v.norm() < 1e-3 && s.omega.norm() < 1e-2,
            "{s:?}"
        );
        assert!((s.p.z - half[2]).abs() < 1.5e-3, "resting at z = {}", s.p.z);
        assert!(tilt < 1e-3, "tilt {tilt} rad");

        // Take-off: U_T = 1.5 m g. Once clear, m v̇_z = ½ m g − K_z v_z, so
        // z(t) = z0 + (a/λ)(t − (1 − e^{−λt})/λ), a = g/2, λ = K_z/m (level, so no thrust tilt).
        let z0 = s.p.z;
        let up = Command {
            thrust: 1.5 * m * g,
            torque: Vector3::zeros(),
        };
        run(&mut plant, &up, &Vector3::zeros(), 1.0);
        let s = plant.state();
        let (a, lambda) = (0.5 * g, veh.drag_translational[2] / m);
        let exact = z0 + a / lambda * (1.0 - (1.0 - (-lambda).exp()) / lambda);
        println!("take-off: z(1 s) − exact = {:.2e} m", s.p.z - exact);
        assert!(!s.on_ground && s.v.z > 0.0);
        // The bound: semi-implicit Euler runs ahead by ½ h_s v(T); drag sampled at the step
        // start lags, leaving v too high by at most ½ h λ v(t), so z by ½ h λ v(T) T; and the
        // resting penetration (< 0.2 mm) is released.
        let v_end = a / lambda * (1.0 - (-lambda).exp());
        let bound = 0.5 * DT / SUBSTEPS as f64 * v_end + 0.5 * DT * lambda * v_end * 1.0 + 2e-4;
        assert!(
            (s.p.z - exact).abs() < bound,
            "z = {} vs {exact} (bound {bound:e})",
            s.p.z
        );
    }
}

fn bits(s: &PlantState) -> Vec<u64> {
    let mut v: Vec<u64> =
        s.p.iter()
            .chain(s.v.iter())
            .chain(s.omega.iter())
            .map(|x| x.to_bits())
            .collect();
    v.extend(s.q.coords.iter().map(|x| x.to_bits()));
    v
}

/// The vehicle with its rotors, tilted, 0.3 m above the ground.
fn tumbling_start() -> (Vehicle, PlantState) {
    let mut veh = Vehicle::default();
    veh.rotors.enabled = true;
    let init = PlantState {
        q: UnitQuaternion::from_euler_angles(0.2, -0.1, 0.4),
        ..PlantState::at_rest(Vector3::new(0.0, 0.0, 0.3))
    };
    (veh, init)
}

/// Falls, hits the ground, then lifts off and tumbles in gusty wind; `k` scales the command.
fn drop_and_tumble(t: f64, k: f64) -> (Command, Vector3<f64>) {
    let cmd = Command {
        thrust: if t < 1.0 {
            0.0
        } else {
            8.0 + k * (7.0 * t).sin()
        },
        torque: Vector3::new(
            0.01 * k * (3.0 * t).sin(),
            -0.01 * (5.0 * t).cos(),
            0.002 * k,
        ),
    };
    let wind = Vector3::new(
        2.0 + (1.3 * t).sin(),
        (0.7 * t).cos(),
        0.3 * (2.1 * t).sin(),
    );
    (cmd, wind)
}

#[test]
fn a_fleet_flies_each_vehicle_as_it_flies_alone() {
    // All start in the same place: were they not filtered from one another they would collide
    // at once. Each lands, slides and lifts off on its own commands, through its own contacts
    // with the ground and its own motors.
    let (veh, init) = tumbling_start();
    let gains = [1.0, -0.5, 2.0, 0.0];
    let mut fleet = Plant::fleet(&veh, &init, DT, gains.len()).unwrap();
    let mut alone: Vec<Plant> = gains
        .iter()
        .map(|_| Plant::new(&veh, &init, DT).unwrap())
        .collect();
    let mut touched = [false; 4];
    for k in 0..5000 {
        let t = k as f64 * DT;
        let (_, wind) = drop_and_tumble(t, 0.0);
        let cmds = gains.map(|g| drop_and_tumble(t, g).0);
        fleet.step_fleet(cmds, &wind);
        for (i, plant) in alone.iter_mut().enumerate() {
            plant.step(&cmds[i], &wind);
            touched[i] |= plant.state().on_ground;
            assert_eq!(
                bits(&fleet.state_of(i)),
                bits(&plant.state()),
                "vehicle {i} left its solo flight at step {k}"
            );
        }
    }
    // The flights did what they are for: every one met the ground, and some left it again.
    assert!(
        touched.iter().all(|&t| t),
        "every vehicle lands: {touched:?}"
    );
    let lifted = alone.iter().filter(|p| !p.state().on_ground).count();
    assert!(
        lifted >= 2,
        "the flights must lift off again ({lifted} did)"
    );
    assert!(Plant::fleet(&veh, &init, DT, 0).is_err());
}

#[test]
fn same_inputs_give_bit_identical_states() {
    let (veh, init) = tumbling_start();
    let mut a = Plant::new(&veh, &init, DT).unwrap();
    let mut b = Plant::new(&veh, &init, DT).unwrap();
    for k in 0..5000 {
        let (cmd, wind) = drop_and_tumble(k as f64 * DT, 1.0);
        a.step(&cmd, &wind);
        b.step(&cmd, &wind);
        assert_eq!(bits(&a.state()), bits(&b.state()), "diverged at step {k}");
        assert_eq!(
            a.rotor_thrusts().map(|f| f.map(f64::to_bits)),
            b.rotor_thrusts().map(|f| f.map(f64::to_bits))
        );
    }
}

#[test]
fn rotor_profile_applies_lagged_saturated_thrusts() {
    let mut veh = Vehicle::default();
    assert!(
        Plant::new(&veh, &PlantState::at_rest(Vector3::new(0.0, 0.0, 2.0)), DT)
            .unwrap()
            .rotor_thrusts()
            .is_none()
    );
    veh.rotors = Rotors {
        enabled: true,
        ..Rotors::default()
    };
    let tau = veh.rotors.time_constant_s;
    let init = PlantState::at_rest(Vector3::new(0.0, 0.0, 50.0));
    let mut plant = Plant::new(&veh, &init, DT).unwrap();
    let trim = veh.mass_kg * veh.gravity_mps2 / 4.0;
    // A yaw command through the mixer: rotors 0 and 2 (clockwise) up, 1 and 3 down, by
    // τ_z / (4k) each once the lag has settled; after one time constant 1 − 1/e of it.
    let yaw = 0.02;
    let cmd = Command {
        thrust: 4.0 * trim,
        torque: Vector3::new(0.0, 0.0, yaw),
    };
    let df = yaw / (4.0 * veh.rotors.yaw_moment_per_thrust_m);
    run(&mut plant, &cmd, &Vector3::zeros(), tau);
    let f = plant.rotor_thrusts().unwrap();
    let frac = 1.0 - (-1f64).exp();
    for (i, s) in [1.0, -1.0, 1.0, -1.0].iter().enumerate() {
        assert!(
            (f[i] - (trim + s * df * frac)).abs() < 1e-9,
            "rotor {i}: {}",
            f[i]
        );
    }
    // The yaw torque produced spins the body up about z (no drag about z in 20 ms to speak of).
    assert!(plant.state().omega.z > 0.0);
    // Saturation: ask for ten times the weight; four rotors give at most 4 thrust_max.
    let mut plant = Plant::new(&veh, &init, DT).unwrap();
    let big = Command {
        thrust: 10.0 * 4.0 * trim,
        torque: Vector3::zeros(),
    };
    run(&mut plant, &big, &Vector3::zeros(), 0.5);
    assert!(
        plant
            .rotor_thrusts()
            .unwrap()
            .iter()
            .all(|f| (f - veh.rotors.thrust_max_n).abs() < 1e-9)
    );
    let v0 = plant.state().v.z;
    plant.step(&big, &Vector3::zeros());
    let a = (plant.state().v.z - v0) / DT;
    let expect = (4.0 * veh.rotors.thrust_max_n - veh.drag_translational[2] * v0) / veh.mass_kg
        - veh.gravity_mps2;
    assert!((a - expect).abs() < 1e-6 * expect.abs(), "{a} vs {expect}");
}

#[test]
fn initial_state_round_trips_through_rapier() {
    let init = PlantState {
        p: Vector3::new(1.0, -1.0, 2.0),
        v: Vector3::new(0.3, -0.2, 0.1),
        q: UnitQuaternion::from_euler_angles(0.0349, -0.0349, -0.2618),
        omega: Vector3::new(0.5, -1.0, 2.0),
        on_ground: true, // ignored
    };
    let s = Plant::new(&Vehicle::default(), &init, DT).unwrap().state();
    assert!((s.p - init.p).norm() < 1e-15 && (s.v - init.v).norm() < 1e-15);
    assert!(s.q.angle_to(&init.q) < 1e-15 && (s.omega - init.omega).norm() < 1e-14);
    assert!(!s.on_ground);
}

#[test]
fn bad_parameters_name_the_field_and_limit() {
    let init = PlantState::at_rest(Vector3::new(0.0, 0.0, 1.0));
    let e = Plant::new(&Vehicle::default(), &init, 0.0).err().unwrap();
    assert_eq!(e.field, "dt");
    assert!(
        e.to_string().contains("[0.000001, 0.01]") || e.to_string().contains("1e-6"),
        "{e}"
    );
    let e = Plant::new(
        &Vehicle {
            mass_kg: -1.0,
            ..Vehicle::default()
        },
        &init,
        DT,
    )
    .err()
    .unwrap();
    assert_eq!(e.field, "vehicle.mass_kg");
    let mut veh = Vehicle::default();
    veh.rotors.enabled = true;
    veh.rotors.yaw_moment_per_thrust_m = 0.0;
    let e = Plant::new(&veh, &init, DT).err().unwrap();
    assert_eq!(e.field, "vehicle.rotors.yaw_moment_per_thrust_m");
    let e = Plant::new(
        &Vehicle::default(),
        &PlantState::at_rest(Vector3::new(0.0, 0.0, 0.01)),
        DT,
    )
    .err()
    .unwrap();
    assert_eq!(e.field, "initial.p");
    let nan = PlantState {
        omega: Vector3::new(f64::NAN, 0.0, 0.0),
        ..init
    };
    assert_eq!(
        Plant::new(&Vehicle::default(), &nan, DT)
            .err()
            .unwrap()
            .field,
        "initial.omega"
    );
}

#[test]
fn non_finite_inputs_cut_the_motors_instead_of_poisoning_the_body() {
    let veh = Vehicle::default();
    let mut plant =
        Plant::new(&veh, &PlantState::at_rest(Vector3::new(0.0, 0.0, 5.0)), DT).unwrap();
    plant.step(
        &Command {
            thrust: f64::NAN,
            torque: Vector3::zeros(),
        },
        &Vector3::new(f64::INFINITY, 0.0, 0.0),
    );
    let s = plant.state();
    assert!((s.v.z + veh.gravity_mps2 * DT).abs() < 1e-12, "{s:?}");
    plant.step(&hover_thrust(&veh), &Vector3::zeros());
    assert!(plant.state().p.iter().all(|x| x.is_finite()));
}
