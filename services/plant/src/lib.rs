//! The vehicle: one rapier3d-f64 rigid body obeying eqs 6–7 of the paper, on a flat ground.
//!
//! ```text
//! m v̇ = U_T R e3 − m g e3 + F_aero,        F_aero = −K_dT (v − v_wind)       (world frame)
//! J ω̇ = −ω × Jω + Γ − l K_dR ω + d_R,      d_R = (h e3) × (Rᵀ F_aero)         (body frame)
//! ```
//!
//! `F_aero` is the paper's drag `−K_dT v` taken on the air-relative velocity (docs/paper-notes.md (a)), with
//! `K_dT` constant in the world frame as eq 6 writes it; it acts at the centre of pressure, `h`
//! above the centre of mass, which gives the wind torque `d_R`. `(U_T, Γ)` are applied directly
//! (docs/paper-notes.md (k)) unless the rotor profile is on (see [`Mixer`] for the layout).
//!
//! rapier integrates (semi-implicit Euler over [`SUBSTEPS`] substeps) and owns the contact with
//! the ground. Gravity is handed to rapier as its world gravity rather than added as a force:
//! it enters the same per-substep velocity increment as our forces either way, but rapier
//! applies it as an acceleration (exact for any mass) and the vehicle's `g` is then the only
//! gravity in the world, with nothing to keep in step.
//!
//! # The gyroscopic term
//!
//! rapier 0.36 has one (`RigidBodyBuilder::gyroscopic_forces_enabled`, on by default): each
//! substep it takes an explicit Euler step of the body-frame momentum, `L ← L − h ω × L`, and
//! rescales `L` back to its old norm (`gyroscopic_corrected_angvel` in `dynamics/rigid_body.rs`).
//! That keeps `|L|` exactly but is first order in energy: the rescale changes it by
//! `½ h² |ω×L|² (u·J⁻¹u − 2E/|L|²)` per substep, `u` the unit vector along `ω×L`, which for the
//! Table I body is never negative, so a torque-free tumble gains energy linearly in time
//! (5e-4 of it in 5 s at 1 kHz for ω0 = (2, −1, 3) rad/s; 4e-3 in 40 s). Besides, rapier holds
//! each torque fixed in the world over the step while the body turns, so a body-fixed torque
//! lands at the step-start attitude: another O(h) global error.
//!
//! So the plant turns rapier's correction off and hands rapier the whole rotational right-hand
//! side as one explicit-midpoint (second-order) increment, pre-rotated so that rapier's substep
//! pattern delivers it exactly in the body frame ([`Plant::step`]). Energy error in the same
//! tumble: 3e-8 in 5 s, quartering with the step. What remains first order is rapier's attitude
//! update itself (it turns the body with the end-of-substep ω), a bounded lag of
//! `(h_s/2)(ω(t) − ω(0))` that tilts `L` by ~2e-4 at 1 kHz, the rotational twin of the free-fall
//! offset `½ g h_s t`. `tests/physics.rs` measures all three schemes.
//!
//! # Fleets
//!
//! One world can fly several copies of the vehicle ([`Plant::fleet`]), each on its own
//! commands, collision-filtered from one another so that each touches only the ground. Each
//! one's trajectory is bit for bit the one it flies alone (rapier integrates every body on its
//! own and solves each contact on its own bodies), while rapier's per-step cost, nearly all of
//! it fixed overhead for a single body, is shared: the suite flies every law of a case in one
//! world.

#![forbid(unsafe_code)]

pub mod node;
pub mod process;
mod rotors;
pub mod sensors;

pub use rotors::Mixer;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rapier3d_f64::prelude as rp;
use skyloop_types::{ConfigError, Validate, Vehicle};

use rotors::RotorLayer;

/// Rigid-body state, SI units. `q` rotates body to world (Hamilton); `omega` is in the body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    pub p: Vector3<f64>,
    pub v: Vector3<f64>,
    pub q: UnitQuaternion<f64>,
    /// Angular velocity, body frame, rad/s.
    pub omega: Vector3<f64>,
    /// The collision box touches the ground (its lowest corner within [`ON_GROUND_TOLERANCE_M`]).
    pub on_ground: bool,
}

impl PlantState {
    /// At rest at `p`, level.
    pub fn at_rest(p: Vector3<f64>) -> Self {
        Self {
            p,
            v: Vector3::zeros(),
            q: UnitQuaternion::identity(),
            omega: Vector3::zeros(),
            on_ground: false,
        }
    }
}

/// Actuator command held over one step: collective thrust along +body z (N) and body torque (N·m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub thrust: f64,
    pub torque: Vector3<f64>,
}

/// A parameter or initial state the plant cannot run with.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("`{field}` = {value} is out of range: it must be {limit}")]
pub struct PlantError {
    pub field: String,
    pub value: String,
    pub limit: String,
}

impl PlantError {
    fn new(field: &str, value: impl std::fmt::Debug, limit: &str) -> Self {
        Self {
            field: field.to_string(),
            value: format!("{value:?}"),
            limit: limit.to_string(),
        }
    }
}

impl From<ConfigError> for PlantError {
    fn from(e: ConfigError) -> Self {
        match e {
            ConfigError::OutOfRange {
                field,
                value,
                limit,
            } => Self {
                field,
                value,
                limit,
            },
            other => Self {
                field: "vehicle".into(),
                value: "?".into(),
                limit: other.to_string(),
            },
        }
    }
}

/// Largest step the plant accepts, s. The contact, the drag and the attitude dynamics
/// (ωn ≈ 20 rad/s, docs/paper-notes.md (h)) are resolved well at 1 kHz; beyond 100 Hz they are not.
pub const MAX_DT_S: f64 = 0.01;
/// Smallest step, s (the scenario's own lower bound).
pub const MIN_DT_S: f64 = 1e-6;
/// Lowest corner of the collision box at most this high counts as on the ground, m.
pub const ON_GROUND_TOLERANCE_M: f64 = 1e-3;
/// rapier substeps per step (`IntegrationParameters::num_solver_iterations`, rapier's default):
/// the plant's conversion of body-frame loads depends on it (see [`Plant::step`]).
pub const SUBSTEPS: usize = 4;
/// Penetration rapier leaves uncorrected, m (its default is 5 mm).
const ALLOWED_PENETRATION_M: f64 = 1e-3;
const FRICTION: f64 = 0.8;
/// Half width of the ground slab, m: far beyond any mission, small enough for its contact
/// geometry to stay well conditioned in f64.
pub const GROUND_HALF_WIDTH_M: f64 = 1.0e4;

/// How the rotational right-hand side reaches rapier. Only [`GyroScheme::Midpoint`] is for use;
/// the others stay so that the tests can show what it fixes.
#[doc(hidden)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GyroScheme {
    /// No gyroscopic term at all.
    None,
    /// rapier's own per-substep correction; loads at the step-start attitude.
    Rapier,
    /// The plant's explicit-midpoint increment (the default).
    Midpoint,
}

/// The vehicle (or a fleet of copies of it) and its world.
pub struct Plant {
    dt: f64,
    inertia: Vector3<f64>,
    drag_t: Vector3<f64>,
    /// `l K_dR`, N·m·s.
    drag_r: Vector3<f64>,
    cop_m: f64,
    half_extents: Vector3<f64>,
    gyro: GyroScheme,
    /// `(S − 1)/(2S)` for S rapier substeps: see [`Plant::step`].
    torque_lead: f64,

    gravity: rp::Vector,
    params: rp::IntegrationParameters,
    pipeline: rp::PhysicsPipeline,
    islands: rp::IslandManager,
    broad_phase: rp::BroadPhaseBvh,
    narrow_phase: rp::NarrowPhase,
    bodies: rp::RigidBodySet,
    colliders: rp::ColliderSet,
    impulse_joints: rp::ImpulseJointSet,
    multibody_joints: rp::MultibodyJointSet,
    soft_bodies: rp::SoftBodySet,
    ccd: rp::CCDSolver,
    airframes: Vec<Airframe>,
    /// What a new airframe is built from ([`Plant::place`]).
    vehicle: Vehicle,
}

/// One vehicle of the world: its rigid body and, with the rotor profile on, its motors.
struct Airframe {
    body: rp::RigidBodyHandle,
    rotors: Option<RotorLayer>,
}

/// Collision groups: the ground meets every vehicle, a vehicle meets only the ground.
fn ground_groups() -> rp::InteractionGroups {
    rp::InteractionGroups::new(
        rp::Group::GROUP_1,
        rp::Group::ALL,
        rp::InteractionTestMode::And,
    )
}
fn vehicle_groups() -> rp::InteractionGroups {
    rp::InteractionGroups::new(
        rp::Group::GROUP_2,
        rp::Group::GROUP_1,
        rp::InteractionTestMode::And,
    )
}

// The plant's edge: nalgebra inside, glam at rapier's API.
fn to_rp(v: &Vector3<f64>) -> rp::Vector {
    rp::Vector::new(v.x, v.y, v.z)
}
fn from_rp(v: rp::Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}
fn rot_to_rp(q: &UnitQuaternion<f64>) -> rp::Rotation {
    rp::Rotation::from_xyzw(q.i, q.j, q.k, q.w)
}
fn rot_from_rp(r: &rp::Rotation) -> UnitQuaternion<f64> {
    // rapier renormalises every substep; renormalise anyway so the type's invariant is ours.
    UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z))
}

impl Plant {
    /// A plant at `initial` (its `on_ground` is ignored: the plant derives it) stepping by `dt`.
    pub fn new(vehicle: &Vehicle, initial: &PlantState, dt: f64) -> Result<Plant, PlantError> {
        Self::build(vehicle, initial, dt, GyroScheme::Midpoint, 1)
    }

    /// `n` copies of the vehicle, all at `initial`, each flown on its own commands
    /// ([`Plant::step_fleet`]) and each touching only the ground (see the module's "Fleets").
    pub fn fleet(
        vehicle: &Vehicle,
        initial: &PlantState,
        dt: f64,
        n: usize,
    ) -> Result<Plant, PlantError> {
        if n == 0 {
            return Err(PlantError::new("fleet size", n, ">= 1"));
        }
        Self::build(vehicle, initial, dt, GyroScheme::Midpoint, n)
    }

    #[doc(hidden)]
    pub fn with_gyro_scheme(
        vehicle: &Vehicle,
        initial: &PlantState,
        dt: f64,
        gyro: GyroScheme,
    ) -> Result<Plant, PlantError> {
        Self::build(vehicle, initial, dt, gyro, 1)
    }

    fn build(
        vehicle: &Vehicle,
        initial: &PlantState,
        dt: f64,
        gyro: GyroScheme,
        n: usize,
    ) -> Result<Plant, PlantError> {
        vehicle.validate("vehicle")?;
        if !(dt.is_finite() && (MIN_DT_S..=MAX_DT_S).contains(&dt)) {
            return Err(PlantError::new(
                "dt",
                dt,
                &format!("finite and in [{MIN_DT_S}, {MAX_DT_S}] s"),
            ));
        }
        let r = &vehicle.rotors;
        if r.enabled && r.yaw_moment_per_thrust_m <= 0.0 {
            // With k = 0 the mixer cannot make yaw torque, so it has no inverse.
            return Err(PlantError::new(
                "vehicle.rotors.yaw_moment_per_thrust_m",
                r.yaw_moment_per_thrust_m,
                "> 0 when rotors.enabled",
            ));
        }
        let half_extents = Vector3::from(vehicle.collision_half_extents_m);
        check_initial(initial, &half_extents)?;

        let mut params = rp::IntegrationParameters {
            dt,
            num_solver_iterations: SUBSTEPS,
            ..Default::default()
        };
        params.normalized_allowed_linear_error = ALLOWED_PENETRATION_M / params.length_unit;
        let substeps = SUBSTEPS as f64;

        let bodies = rp::RigidBodySet::new();
        let mut colliders = rp::ColliderSet::new();
        // The ground: a slab whose top face is z = 0. Not a half-space: its bounding box is
        // unbounded, so the broad phase pairs it with the vehicle at any height and the narrow
        // phase runs every step (4.5 µs a step in flight against 3.1 µs with the slab).
        let g = GROUND_HALF_WIDTH_M;
        colliders.insert(
            rp::ColliderBuilder::cuboid(g, g, 1.0)
                .translation(rp::Vector::new(0.0, 0.0, -1.0))
                .friction(FRICTION)
                .collision_groups(ground_groups())
                .build(),
        );
        let inertia = Vector3::from(vehicle.inertia_kgm2);
        let mut plant = Plant {
            dt,
            inertia,
            drag_t: Vector3::from(vehicle.drag_translational),
            drag_r: Vector3::from(vehicle.drag_rotational) * vehicle.drag_radius_m,
            cop_m: vehicle.center_of_pressure_m,
            half_extents,
            gyro,
            torque_lead: (substeps - 1.0) / (2.0 * substeps),
            gravity: rp::Vector::new(0.0, 0.0, -vehicle.gravity_mps2),
            params,
            pipeline: rp::PhysicsPipeline::new(),
            islands: rp::IslandManager::new(),
            broad_phase: rp::BroadPhaseBvh::new(),
            narrow_phase: rp::NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: rp::ImpulseJointSet::new(),
            multibody_joints: rp::MultibodyJointSet::new(),
            soft_bodies: rp::SoftBodySet::new(),
            ccd: rp::CCDSolver::new(),
            airframes: Vec::with_capacity(n),
            vehicle: vehicle.clone(),
        };
        for _ in 0..n {
            let airframe = plant.airframe(initial);
            plant.airframes.push(airframe);
        }
        Ok(plant)
    }

    /// A new airframe at `initial`: its body, its collider, and with the rotor profile on its motors at hover trim.
    fn airframe(&mut self, initial: &PlantState) -> Airframe {
        let vehicle = &self.vehicle;
        let r = &vehicle.rotors;
        let e = &self.half_extents;
        let body = self.bodies.insert(
            rp::RigidBodyBuilder::dynamic()
                .pose(rp::Pose::from_parts(
                    to_rp(&initial.p),
                    rot_to_rp(&initial.q),
                ))
                .linvel(to_rp(&initial.v))
                .angvel(to_rp(&(initial.q * initial.omega)))
                // Mass and inertia are the vehicle's, not the box's (its collider has no density).
                .additional_mass_properties(rp::MassProperties::new(
                    rp::Vector::ZERO,
                    vehicle.mass_kg,
                    to_rp(&self.inertia),
                ))
                .gyroscopic_forces_enabled(self.gyro == GyroScheme::Rapier)
                // A sleeping body would ignore a small thrust change; a plant never sleeps.
                .can_sleep(false)
                // rapier caps a body's rotation at 45° per step unless told otherwise; the plant
                // must not silently clip physics (at 1 kHz the cap is 785 rad/s anyway).
                .allow_fast_rotation(true),
        );
        self.colliders.insert_with_parent(
            rp::ColliderBuilder::cuboid(e.x, e.y, e.z)
                .density(0.0)
                .friction(FRICTION)
                .collision_groups(vehicle_groups())
                .build(),
            body,
            &mut self.bodies,
        );
        // Start at hover trim so a plant started in the air does not drop while the motors spin up.
        let rotors = r.enabled.then(|| {
            RotorLayer::new(
                r,
                vehicle.arm_m,
                vehicle.mass_kg * vehicle.gravity_mps2 / 4.0,
            )
        });
        Airframe { body, rotors }
    }

    /// Puts vehicle `i` at `initial` as a new vehicle: its body and collider are replaced, so no
    /// contact, motor or solver state of its earlier flight carries over, and it flies on bit
    /// for bit as a vehicle built there ([`Plant::fleet`]) would.
    pub fn place(&mut self, i: usize, initial: &PlantState) -> Result<(), PlantError> {
        check_initial(initial, &self.half_extents)?;
        self.bodies.remove(
            self.airframes[i].body,
            &mut self.islands,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            true,
        );
        self.airframes[i] = self.airframe(initial);
        Ok(())
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Advances one physics step of dt with `cmd` and the world-frame wind velocity (air velocity).
    ///
    /// A non-finite command or wind component is taken as zero (motors cut, still air) rather
    /// than handed to rapier, which would quarantine the body for good.
    ///
    /// Loads, with `h = dt`, `S` rapier substeps, state `(q, ω)` at the step start:
    /// 1. `τ(ω) = Γ − l K_dR ω + d_R`, `f(ω) = J⁻¹(τ(ω) − ω × Jω)`; midpoint `ω̄ = ω + ½h f(ω)`.
    ///    The body-frame increment wanted is `Δω = h f(ω̄)` (explicit midpoint, second order).
    /// 2. rapier adds a world torque τ_w as `S` equal world-frame increments `(h/S) I_w⁻¹ τ_w`
    ///    while the body turns by `h ω̄`; seen from the body, those increments are turned back
    ///    by `(S−1)/(2S)` of that turn on average (an O(h²) error per step if ignored). So the
    ///    acceleration is handed over pre-turned, `α' = Exp((S−1)/(2S) h ω̄) f(ω̄)`, as the world
    ///    torque `τ_w = R J α'` (rapier divides by `I_w = R J Rᵀ`).
    /// 3. Thrust `U_T R e3` is applied at the mid-step attitude `R Exp(½ h ω̄)`, the second-order
    ///    quadrature of a body-fixed force over the step.
    pub fn step(&mut self, cmd: &Command, wind: &Vector3<f64>) {
        self.step_fleet(std::iter::once(*cmd), wind);
    }

    /// Advances every vehicle one step, vehicle `i` on `cmds[i]`, all in the same wind (as
    /// [`Plant::step`] does one).
    ///
    /// # Panics
    /// If `cmds` does not hold one command per vehicle.
    pub fn step_fleet<I>(&mut self, cmds: I, wind: &Vector3<f64>)
    where
        I: IntoIterator<Item = Command>,
        I::IntoIter: ExactSizeIterator,
    {
        self.step_each(cmds.into_iter().map(|c| (c, *wind)));
    }

    /// Advances every vehicle one step, vehicle `i` on the `i`-th command and in the `i`-th
    /// wind: a fleet whose vehicles fly apart, each in weather of its own.
    ///
    /// # Panics
    /// If there is not one (command, wind) per vehicle.
    pub fn step_each<I>(&mut self, loads: I)
    where
        I: IntoIterator<Item = (Command, Vector3<f64>)>,
        I::IntoIter: ExactSizeIterator,
    {
        let loads = loads.into_iter();
        assert_eq!(loads.len(), self.airframes.len(), "one command per vehicle");
        for (i, (cmd, wind)) in loads.enumerate() {
            let wind = if wind.iter().all(|x| x.is_finite()) {
                wind
            } else {
                Vector3::zeros()
            };
            self.load(i, &cmd, &wind);
        }
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// Hands vehicle `i`'s loads of the coming step to rapier.
    fn load(&mut self, i: usize, cmd: &Command, wind: &Vector3<f64>) {
        let s = self.state_of(i);
        let finite = cmd.thrust.is_finite() && cmd.torque.iter().all(|x| x.is_finite());
        let (thrust, torque) = if finite {
            (cmd.thrust, cmd.torque)
        } else {
            (0.0, Vector3::zeros())
        };
        let airframe = &mut self.airframes[i];
        let (thrust, torque) = match &mut airframe.rotors {
            Some(r) => r.step(thrust, &torque, self.dt),
            None => (thrust, torque),
        };

        let f_aero = -self.drag_t.component_mul(&(s.v - wind));
        let d_r = Vector3::new(0.0, 0.0, self.cop_m).cross(&(s.q.inverse() * f_aero));
        let j = self.inertia;
        let body_torque = |w: &Vector3<f64>| torque + d_r - self.drag_r.component_mul(w);
        let (force_w, torque_w) = match self.gyro {
            GyroScheme::None | GyroScheme::Rapier => (
                s.q * Vector3::z() * thrust + f_aero,
                s.q * body_torque(&s.omega),
            ),
            GyroScheme::Midpoint => {
                let h = self.dt;
                let accel = |w: &Vector3<f64>| {
                    (body_torque(w) - w.cross(&j.component_mul(w))).component_div(&j)
                };
                let w_mid = s.omega + accel(&s.omega) * (0.5 * h);
                let alpha = UnitQuaternion::from_scaled_axis(w_mid * (self.torque_lead * h))
                    * accel(&w_mid);
                let q_mid = s.q * UnitQuaternion::from_scaled_axis(w_mid * (0.5 * h));
                (
                    q_mid * Vector3::z() * thrust + f_aero,
                    s.q * j.component_mul(&alpha),
                )
            }
        };

        let rb = &mut self.bodies[self.airframes[i].body];
        rb.reset_forces(false);
        rb.reset_torques(false);
        rb.add_force(to_rp(&force_w), true);
        rb.add_torque(to_rp(&torque_w), true);
    }

    /// The (first) vehicle's state.
    pub fn state(&self) -> PlantState {
        self.state_of(0)
    }

    /// Vehicle `i`'s state.
    pub fn state_of(&self, i: usize) -> PlantState {
        let rb = &self.bodies[self.airframes[i].body];
        let p = from_rp(rb.translation());
        let q = rot_from_rp(rb.rotation());
        PlantState {
            p,
            v: from_rp(rb.linvel()),
            q,
            omega: q.inverse() * from_rp(rb.angvel()),
            on_ground: lowest_point(&p, &q, &self.half_extents) <= ON_GROUND_TOLERANCE_M,
        }
    }

    /// With the rotor profile on: the four rotor thrusts actually produced (after lag and limits). None otherwise.
    pub fn rotor_thrusts(&self) -> Option<[f64; 4]> {
        self.airframes[0].rotors.as_ref().map(RotorLayer::thrusts)
    }
}

/// An initial state the plant can start from: finite, its collision box above the ground.
fn check_initial(initial: &PlantState, half_extents: &Vector3<f64>) -> Result<(), PlantError> {
    let finite = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
    for (name, v) in [
        ("initial.p", &initial.p),
        ("initial.v", &initial.v),
        ("initial.omega", &initial.omega),
    ] {
        if !finite(v) {
            return Err(PlantError::new(name, v, "finite in every component"));
        }
    }
    if !initial.q.coords.iter().all(|x| x.is_finite()) {
        return Err(PlantError::new(
            "initial.q",
            initial.q,
            "a finite unit quaternion",
        ));
    }
    let lowest = lowest_point(&initial.p, &initial.q, half_extents);
    // A state saved while resting sits up to the allowed penetration into the ground.
    if lowest < -ALLOWED_PENETRATION_M {
        return Err(PlantError::new(
            "initial.p",
            initial.p,
            &format!(
                "such that the collision box is above the ground z = 0 (within {ALLOWED_PENETRATION_M} m)"
            ),
        ));
    }
    Ok(())
}

/// Height of the lowest corner of the collision box: the support point of the box along −z.
fn lowest_point(p: &Vector3<f64>, q: &UnitQuaternion<f64>, half: &Vector3<f64>) -> f64 {
    let r = q.to_rotation_matrix();
    let reach: f64 = (0..3).map(|j| r[(2, j)].abs() * half[j]).sum();
    p.z - reach
}
