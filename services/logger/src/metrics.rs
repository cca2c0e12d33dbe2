//! Tracking metrics and the run summary. The same accumulator runs in the in-process
//! runner, in the process graph's logger and in `skyloop report`, so their numbers agree.

use serde::{Deserialize, Serialize};
use skyloop_types::VehicleState;

use crate::lost::LogLost;

/// JSON has no NaN or infinity: serde_json writes them as `null`, read back here as NaN, so
/// that a failed run's summary still reads (and still shows it failed).
fn null_is_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Root-mean-square tracking error per axis and in 3D (the RMS of ‖e‖, docs/paper-notes.md (o)), m.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Rms {
    #[serde(deserialize_with = "null_is_nan")]
    pub x: f64,
    #[serde(deserialize_with = "null_is_nan")]
    pub y: f64,
    #[serde(deserialize_with = "null_is_nan")]
    pub z: f64,
    #[serde(deserialize_with = "null_is_nan")]
    pub xyz: f64,
}

/// Sums of squares over a window; turned into [`Rms`] at the end.
#[derive(Debug, Clone, Copy, Default)]
struct SquareSums {
    n: u64,
    e2: [f64; 3],
    max_norm: f64,
}

impl SquareSums {
    fn add(&mut self, e: [f64; 3]) {
        self.n += 1;
        for (sum, x) in self.e2.iter_mut().zip(e) {
            *sum += x * x;
        }
        let norm = (e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt();
        // Not f64::max, which would drop a NaN: a NaN error is the news, not noise.
        if norm.is_nan() || norm > self.max_norm {
            self.max_norm = norm;
        }
    }

    fn rms(&self) -> Rms {
        if self.n == 0 {
            return Rms::default();
        }
        let n = self.n as f64;
        let [x, y, z] = self.e2.map(|s| (s / n).sqrt());
        Rms {
            x,
            y,
            z,
            xyz: (x * x + y * y + z * z).sqrt(),
        }
    }
}

/// Accumulates the error `p − p_ref` and the control effort at every physics tick.
#[derive(Debug, Clone, Default)]
pub struct Metrics {
    window_start_s: f64,
    all: SquareSums,
    window: SquareSums,
    /// Ticks with a control output, and its sums of squares.
    outputs: u64,
    thrust2: f64,
    torque2: f64,
    non_finite: NonFinite,
}

/// Ticks whose control output (thrust or torque) was NaN or infinite: a run with any is a
/// failed run, whatever its error figures say (the plant flies such a tick with motors off).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct NonFinite {
    pub ticks: u64,
    /// Simulated time of the first, s.
    pub first_s: Option<f64>,
}

/// Control effort over the run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    /// RMS of the collective thrust U_T, N.
    #[serde(deserialize_with = "null_is_nan")]
    pub thrust_rms_n: f64,
    /// RMS of ‖Γ‖, N·m.
    #[serde(deserialize_with = "null_is_nan")]
    pub torque_rms_nm: f64,
}

/// What every run reports. `rms` and `rms_after_15s` keep their names whatever the window
/// start is; `rms_window_start_s` says where the second window began.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub controller: String,
    pub rms: Rms,
    pub rms_after_15s: Rms,
    pub rms_window_start_s: f64,
    #[serde(deserialize_with = "null_is_nan")]
    pub max_error_m: f64,
    #[serde(deserialize_with = "null_is_nan")]
    pub max_error_after_15s_m: f64,
    pub effort: Effort,
    pub steps: u64,
    pub sim_s: f64,
    pub wall_s: f64,
    pub seed: u64,
    /// FNV-1a 64 of the final state's bits, hex: equal exactly when the runs are bit-identical.
    pub final_state_hash: String,
    /// Which readings of docs/paper-notes.md produced the numbers.
    pub reading: String,
    /// Ticks whose control output was not finite (none in a sound run).
    #[serde(default)]
    pub non_finite_output: NonFinite,
    /// What the recording lost, by topic ([`crate::lost`]); absent when nothing was.
    #[serde(default, skip_serializing_if = "LogLost::is_empty")]
    pub log_lost: LogLost,
}

impl Metrics {
    pub fn new(window_start_s: f64) -> Self {
        Self {
            window_start_s,
            ..Default::default()
        }
    }

    /// Adds one tick at simulated time `t`, with its control output `(thrust, torque)` when
    /// the graph has one (not over a HIL link cut at the attitude setpoint).
    pub fn add(&mut self, t: f64, p: [f64; 3], p_ref: [f64; 3], output: Option<(f64, [f64; 3])>) {
        let e = [p[0] - p_ref[0], p[1] - p_ref[1], p[2] - p_ref[2]];
        self.all.add(e);
        if t >= self.window_start_s - 1e-12 {
            self.window.add(e);
        }
        let Some((thrust, torque)) = output else {
            return;
        };
        self.outputs += 1;
        self.thrust2 += thrust * thrust;
        self.torque2 += torque.iter().map(|x| x * x).sum::<f64>();
        if !(thrust.is_finite() && torque.iter().all(|x| x.is_finite())) {
            self.non_finite.ticks += 1;
            self.non_finite.first_s.get_or_insert(t);
        }
    }

    pub fn steps(&self) -> u64 {
        self.all.n
    }

    pub fn rms(&self) -> Rms {
        self.all.rms()
    }

    pub fn rms_window(&self) -> Rms {
        self.window.rms()
    }

    /// NaN (null in JSON) when no tick had a control output.
    pub fn effort(&self) -> Effort {
        let n = if self.outputs == 0 {
            f64::NAN
        } else {
            self.outputs as f64
        };
        Effort {
            thrust_rms_n: (self.thrust2 / n).sqrt(),
            torque_rms_nm: (self.torque2 / n).sqrt(),
        }
    }

    /// Finishes into a summary.
    #[allow(clippy::too_many_arguments)]
    pub fn summary(
        &self,
        controller: &str,
        seed: u64,
        sim_s: f64,
        wall_s: f64,
        final_state: &VehicleState,
        reading: String,
    ) -> Summary {
        Summary {
            controller: controller.to_string(),
            rms: self.all.rms(),
            rms_after_15s: self.window.rms(),
            rms_window_start_s: self.window_start_s,
            max_error_m: self.all.max_norm,
            max_error_after_15s_m: self.window.max_norm,
            effort: self.effort(),
            steps: self.all.n,
            sim_s,
            wall_s,
            seed,
            final_state_hash: state_hash(final_state),
            reading,
            non_finite_output: self.non_finite,
            log_lost: LogLost::new(),
        }
    }
}

/// FNV-1a 64 over the bits of p, v, q, ω (not the header: its wall-clock stamps differ).
pub fn state_hash(s: &VehicleState) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for x in s.p.iter().chain(&s.v).chain(&s.q).chain(&s.omega) {
        for b in x.to_bits().to_le_bytes() {
            h ^= b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_3d_is_the_root_sum_of_axis_squares() {
        let mut m = Metrics::new(1.0);
        m.add(0.0, [3.0, 0.0, 0.0], [0.0; 3], Some((0.0, [0.0; 3])));
        m.add(1.0, [0.0, 4.0, 0.0], [0.0; 3], Some((0.0, [0.0; 3])));
        let r = m.rms();
        assert!((r.x - (4.5f64).sqrt()).abs() < 1e-12 && (r.y - 8.0f64.sqrt()).abs() < 1e-12);
        assert!((r.xyz - 12.5f64.sqrt()).abs() < 1e-12);
        assert_eq!(m.rms_window().y, 4.0);
        assert_eq!(m.rms_window().x, 0.0);
    }

    #[test]
    fn a_nan_is_counted_and_never_hidden_by_the_maximum() {
        let mut m = Metrics::new(0.0);
        m.add(0.0, [1.0, 0.0, 0.0], [0.0; 3], Some((6.4, [0.0; 3])));
        m.add(
            0.001,
            [f64::NAN, 0.0, 0.0],
            [0.0; 3],
            Some((6.4, [f64::NAN, 0.0, 0.0])),
        );
        m.add(
            0.002,
            [2.0, 0.0, 0.0],
            [0.0; 3],
            Some((f64::INFINITY, [0.0; 3])),
        );
        let s = m.summary("x", 0, 0.003, 0.0, &VehicleState::default(), String::new());
        assert!(s.max_error_m.is_nan() && s.rms.xyz.is_nan());
        assert_eq!(
            s.non_finite_output,
            NonFinite {
                ticks: 2,
                first_s: Some(0.001)
            }
        );
        assert!(s.effort.torque_rms_nm.is_nan() && s.effort.thrust_rms_n.is_infinite());
    }

    #[test]
    fn hash_sees_every_bit() {
        let a = VehicleState::default();
        let mut b = a;
        b.omega[2] = f64::from_bits(1);
        assert_ne!(state_hash(&a), state_hash(&b));
        let mut c = a;
        c.header.t_pub_ns = 99;
        assert_eq!(state_hash(&a), state_hash(&c));
    }
}
