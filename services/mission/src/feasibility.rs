//! Whether the configured vehicle can fly the configured mission, checked before a run: the
//! peak speed, acceleration, tilt and thrust the reference asks for, sampled at every physics
//! tick of the scenario, against `mission.limits` and the rotors' capacity. A mission beyond
//! them would not test a controller, only saturate it (or overflow it into NaN), so it is
//! refused with the field that set it and the limit it broke.

use nalgebra::Vector3;
use skyloop_types::{Config, Trajectory, tick_time};

use crate::Mission;

/// The most the reference asks of the vehicle over the run, each with the time it peaks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Demand {
    pub speed_mps: Peak,
    pub accel_mps2: Peak,
    /// Tilt of the thrust `m (a + g ẑ)` from the vertical.
    pub tilt_deg: Peak,
    /// `m ‖a + g ẑ‖`, with the plant's mass.
    pub thrust_n: Peak,
}

/// A peak value and when it occurs, s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Peak {
    pub value: f64,
    pub at_s: f64,
}

impl Peak {
    /// Keeps the larger; a NaN wins, so that it is never hidden.
    fn see(&mut self, value: f64, at_s: f64) {
        if value.is_nan() || value > self.value {
            *self = Self { value, at_s };
        }
    }
}

/// A mission beyond the limits: what it asks, which field asked it, the limit it breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "the mission is not feasible: {set_by} asks for a peak {what} of {asked:.4} {unit} at t = {at_s:.3} s, beyond {limit_field} = {limit} {unit}"
)]
pub struct Infeasible {
    pub what: &'static str,
    pub asked: f64,
    pub unit: &'static str,
    pub at_s: f64,
    pub limit_field: &'static str,
    pub limit: f64,
    /// The mission fields, with their values, that shape the reference.
    pub set_by: String,
}

/// The demand of `cfg`'s mission over `cfg.scenario`, as the controllers see it: sampled at
/// every physics tick, speed and acceleration each the larger of the reference's own and the
/// change between ticks over dt (a leg shorter than a tick jumps from vertex to vertex, with
/// zero velocity at every sample).
pub fn demand(cfg: &Config) -> Demand {
    let mission = Mission::new(&cfg.mission);
    let (m, g, dt) = (
        cfg.vehicle.mass_kg,
        cfg.vehicle.gravity_mps2,
        cfg.scenario.dt_s,
    );
    let mut d = Demand::default();
    let mut last = mission.reference(0.0);
    for tick in 0..=cfg.scenario.steps() {
        let t = tick_time(tick, dt);
        let r = mission.reference(t);
        let f = r.a + Vector3::z() * g;
        d.speed_mps
            .see(r.v.norm().max((r.p - last.p).norm() / dt), t);
        d.accel_mps2
            .see(r.a.norm().max((r.v - last.v).norm() / dt), t);
        d.tilt_deg.see(f.xy().norm().atan2(f.z).to_degrees(), t);
        d.thrust_n.see(m * f.norm(), t);
        last = r;
    }
    d
}

/// `cfg`'s demand if it is within the limits, else the first limit it breaks.
pub fn check(cfg: &Config) -> Result<Demand, Infeasible> {
    let d = demand(cfg);
    let limits = &cfg.mission.limits;
    let rotors = 4.0 * cfg.vehicle.rotors.thrust_max_n;
    let checks = [
        (
            "speed",
            d.speed_mps,
            "m/s",
            "mission.limits.max_speed_mps",
            limits.max_speed_mps,
        ),
        (
            "acceleration",
            d.accel_mps2,
            "m/s²",
            "mission.limits.max_accel_mps2",
            limits.max_accel_mps2,
        ),
        (
            "tilt",
            d.tilt_deg,
            "°",
            "mission.limits.max_tilt_deg",
            limits.max_tilt_deg,
        ),
        (
            "thrust",
            d.thrust_n,
            "N",
            "4 × vehicle.rotors.thrust_max_n",
            rotors,
        ),
    ];
    for (what, peak, unit, limit_field, limit) in checks {
        // A NaN demand fails too.
        if peak.value.is_nan() || peak.value > limit {
            return Err(Infeasible {
                what,
                asked: peak.value,
                unit,
                at_s: peak.at_s,
                limit_field,
                limit,
                set_by: set_by(cfg),
            });
        }
    }
    Ok(d)
}

/// The fields that shape the reference of `cfg`'s trajectory.
fn set_by(cfg: &Config) -> String {
    let m = &cfg.mission;
    match m.trajectory {
        Trajectory::Hover => format!("mission.hover_position_m = {:?}", m.hover_position_m),
        Trajectory::Square => format!(
            "the square (mission.leg_s = {} s over mission.vertices_m)",
            m.leg_s
        ),
        Trajectory::Circle | Trajectory::FigureEight => format!(
            "the {} (mission.period_s = {} s, mission.radius_m = {} m)",
            m.trajectory.name(),
            m.period_s,
            m.radius_m
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_square_is_gentle() {
        let d = check(&Config::default()).expect("the paper's scenario is feasible");
        // A quintic leg of length L over T peaks at 10/√3 · L/T² (at τ = ½ ∓ √3/6) and at
        // 15/8 · L/T in speed. The longest leg is √(4² + 2²) m over 20 s.
        let l = 20f64.sqrt();
        let accel = 10.0 / 3f64.sqrt() * l / 400.0;
        assert!((d.accel_mps2.value - accel).abs() < 1e-4 * accel, "{d:?}");
        assert!(
            (d.speed_mps.value - 15.0 / 8.0 * l / 20.0).abs() < 1e-6,
            "{d:?}"
        );
        // Thrust and tilt follow from the same acceleration: at most m (g + a).
        let m_g = 0.65 * 9.81;
        assert!(d.thrust_n.value >= m_g && d.thrust_n.value <= 0.65 * (9.81 + accel) + 1e-9);
        assert!(d.tilt_deg.value < accel.atan2(9.81).to_degrees() + 1e-9);
    }

    #[test]
    fn a_circle_in_a_millisecond_is_refused_naming_its_period() {
        let mut cfg = Config::default();
        cfg.mission.trajectory = Trajectory::Circle;
        cfg.mission.period_s = 0.001;
        let e = check(&cfg).unwrap_err();
        // Speed is checked first: 2π r / T once the ramp is done.
        assert_eq!(e.what, "speed");
        assert!(e.asked > 1e3, "{e}");
        let text = e.to_string();
        assert!(text.contains("mission.period_s = 0.001"), "{text}");
        assert!(text.contains("mission.limits.max_speed_mps = 20"), "{text}");
    }

    #[test]
    fn a_circle_of_one_g_is_flown_but_not_two() {
        // Centripetal acceleration ω² r: with r = 2 m, T = 2π √(r / a). Hovering on the circle,
        // the start blends no offset in, and the ramp's tangential part never adds up to ω² r.
        let mut cfg = Config::default();
        cfg.mission.trajectory = Trajectory::Circle;
        cfg.mission.hover_position_m = [5.0, 1.0, 3.0];
        cfg.mission.period_s = std::f64::consts::TAU * (2.0f64 / 9.81).sqrt();
        let d = check(&cfg).expect("1 g in a circle is within the default limits");
        assert!((d.accel_mps2.value - 9.81).abs() < 0.01, "{d:?}");
        // Tilt 45°: as much sideways as up.
        assert!((d.tilt_deg.value - 45.0).abs() < 0.05, "{d:?}");
        // 1.8 g: within 2 g, but tilted atan(1.8) = 60.9°.
        cfg.mission.period_s /= 1.8f64.sqrt();
        assert_eq!(check(&cfg).unwrap_err().what, "tilt");
    }

    #[test]
    fn a_leg_shorter_than_a_tick_is_refused_though_every_sample_is_at_rest() {
        let mut cfg = Config::default();
        cfg.mission.leg_s = 0.001;
        let e = check(&cfg).unwrap_err();
        // √20 m from one tick to the next.
        assert_eq!(e.what, "speed");
        assert!((e.asked - 20f64.sqrt() / 0.001).abs() < 1e-6, "{e}");
        assert!(e.to_string().contains("mission.leg_s = 0.001"), "{e}");
    }

    #[test]
    fn thrust_is_checked_against_the_rotors() {
        let mut cfg = Config::default();
        // The weight alone (6.4 N) is more than four rotors of 1.5 N.
        cfg.vehicle.rotors.thrust_max_n = 1.5;
        let e = check(&cfg).unwrap_err();
        assert_eq!((e.what, e.limit), ("thrust", 6.0));
        assert!(
            e.to_string().contains("4 × vehicle.rotors.thrust_max_n"),
            "{e}"
        );
    }
}
