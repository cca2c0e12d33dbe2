//! Mean wind plus MIL-F-8785C low-altitude Dryden turbulence (docs/paper-notes.md (p), "The Dryden model").
//!
//! The turbulence is a frozen field advected past a hovering vehicle by the mean wind, so it
//! depends on time alone: a node can compute it ahead of the control tick. Each component is a
//! shaping filter driven by white noise and discretised exactly (`Φ = e^{AT}`, process noise by
//! Van Loan's method), so its samples have exactly the Dryden autocorrelation at every `dt`.
//! The generator is pure: no IPC, no I/O, no clock; one ChaCha8 stream per instance, seeded.
//! [`node`] puts it behind its samples, [`process`] behind shared memory.

#![forbid(unsafe_code)]

mod filter;
pub mod node;
pub mod process;
mod scales;

use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use skyloop_types::WindParams;

pub use scales::{Axis, Scales};

use filter::Shaping;

/// Air velocity at one tick, world frame (z up), m/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WindSample {
    /// Mean plus gust.
    pub velocity: Vector3<f64>,
    /// The turbulent part alone.
    pub gust: Vector3<f64>,
}

/// The Dryden wind generator: call [`Dryden::step`] once per tick, in order.
#[derive(Debug, Clone)]
pub struct Dryden {
    scales: Scales,
    mean: Vector3<f64>,
    enabled: bool,
    /// First tick with wind; the filters start there from their stationary distribution.
    on_tick: u64,
    tick: u64,
    u: Shaping<1>,
    v: Shaping<2>,
    w: Shaping<2>,
    rng: ChaCha8Rng,
}

impl Dryden {
    /// dt: sample period (s); altitude_m: height used for the scale lengths (the wind must depend
    /// on time only, not on the vehicle's state, so it can be computed ahead of the control tick).
    ///
    /// Panics if `dt` is not positive and finite, or if `τ = L/V` is not (a validated
    /// [`WindParams`] has a positive airspeed floor and an altitude floor of at least 1 ft).
    pub fn new(params: &WindParams, dt: f64, altitude_m: f64, seed: u64) -> Self {
        assert!(
            dt > 0.0 && dt.is_finite(),
            "Dryden: dt must be positive and finite, got {dt}"
        );
        let scales = Scales::low_altitude(params, altitude_m);
        assert!(
            scales.airspeed_mps > 0.0 && scales.airspeed_mps.is_finite(),
            "Dryden: airspeed for tau = L/V must be positive (airspeed_floor_mps = {})",
            params.airspeed_floor_mps
        );
        let [tu, tv, tw] = [Axis::U, Axis::V, Axis::W].map(|a| scales.tau_s(a));
        assert!(
            [tu, tv, tw].iter().all(|t| *t > 0.0 && t.is_finite()),
            "Dryden: tau = L/V must be positive and finite, got {tu}, {tv}, {tw} s"
        );
        Self {
            scales,
            mean: Vector3::from(params.mean_mps),
            enabled: params.enabled,
            on_tick: first_tick_at(params.on_at_s, dt),
            tick: 0,
            u: filter::first_order(tu, dt),
            v: filter::second_order(tv, dt),
            w: filter::second_order(tw, dt),
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// Wind at tick k (time t = k*dt). Call once per tick, in order. Returns zero before
    /// params.on_at_s and when !enabled.
    pub fn step(&mut self) -> WindSample {
        let k = self.tick;
        self.tick += 1;
        if !self.enabled || k < self.on_tick {
            return WindSample::default();
        }
        let unit = if k == self.on_tick {
            // Stationary start: no transient at switch-on.
            Vector3::new(
                self.u.start(&mut self.rng),
                self.v.start(&mut self.rng),
                self.w.start(&mut self.rng),
            )
        } else {
            Vector3::new(
                self.u.advance(&mut self.rng),
                self.v.advance(&mut self.rng),
                self.w.advance(&mut self.rng),
            )
        };
        let gust = self.scales.axes * unit.component_mul(&Vector3::from(self.scales.sigma_mps));
        WindSample {
            velocity: self.mean + gust,
            gust,
        }
    }

    /// σ, L, V and the (u, v, w) axes this generator uses.
    pub fn scales(&self) -> &Scales {
        &self.scales
    }

    /// Index of the next tick [`Dryden::step`] will return.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// World-frame columns e_u, e_v, e_w.
    pub fn axes(&self) -> &Matrix3<f64> {
        &self.scales.axes
    }
}

/// First k with k·dt ≥ t_on. A t_on that is a whole number of ticks up to rounding
/// (15 s / 0.001 s = 15000.000000000002) switches on at that tick, not one late.
fn first_tick_at(t_on: f64, dt: f64) -> u64 {
    let x = (t_on / dt).max(0.0);
    let r = x.round();
    (if (x - r).abs() <= 1e-9 * r.max(1.0) {
        r
    } else {
        x.ceil()
    }) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switch_on_tick_survives_rounding() {
        assert_eq!(first_tick_at(15.0, 0.001), 15000);
        assert_eq!(first_tick_at(0.3, 0.1), 3);
        assert_eq!(first_tick_at(0.0, 0.001), 0);
        assert_eq!(first_tick_at(0.0105, 0.001), 11);
        assert_eq!(first_tick_at(1.0, 0.3), 4);
    }
}
