//! Time series of one run, decimated for figures and CSV.

use serde::{Deserialize, Serialize};

/// One row of a run's time series: what Figs 3–8 of the paper plot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    /// Simulated time, s.
    pub t: f64,
    /// Position and its reference, m.
    pub p: [f64; 3],
    pub p_ref: [f64; 3],
    /// Velocity and its reference, m/s.
    pub v: [f64; 3],
    pub v_ref: [f64; 3],
    /// ZYX Euler angles (roll, pitch, yaw) of the attitude and of the desired attitude, rad.
    pub euler: [f64; 3],
    pub euler_ref: [f64; 3],
    /// Collective thrust, N, and body torque, N·m, as applied.
    pub thrust: f64,
    pub torque: [f64; 3],
    /// Disturbance estimates Δ̂_T (m/s²) and Δ̂_R (N·m).
    pub delta_t_hat: [f64; 3],
    pub delta_r_hat: [f64; 3],
    /// Wind velocity at the vehicle, m/s.
    pub wind: [f64; 3],
}

/// A run's time series.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Controller name (figure legends).
    pub controller: String,
    pub rows: Vec<TraceRow>,
}

impl TraceRow {
    /// CSV header matching [`TraceRow::csv`].
    pub const CSV_HEADER: &'static str = "t,px,py,pz,px_ref,py_ref,pz_ref,vx,vy,vz,vx_ref,vy_ref,vz_ref,roll,pitch,yaw,roll_ref,pitch_ref,yaw_ref,thrust,tau_x,tau_y,tau_z,dt_hat_x,dt_hat_y,dt_hat_z,dr_hat_x,dr_hat_y,dr_hat_z,wind_x,wind_y,wind_z";

    pub fn csv(&self) -> String {
        let mut out = format!("{}", self.t);
        for a in [
            self.p,
            self.p_ref,
            self.v,
            self.v_ref,
            self.euler,
            self.euler_ref,
        ] {
            for x in a {
                out.push_str(&format!(",{x}"));
            }
        }
        out.push_str(&format!(",{}", self.thrust));
        for a in [self.torque, self.delta_t_hat, self.delta_r_hat, self.wind] {
            for x in a {
                out.push_str(&format!(",{x}"));
            }
        }
        out
    }
}

impl Trace {
    /// The whole series as CSV text.
    pub fn to_csv(&self) -> String {
        let mut s = String::with_capacity(self.rows.len() * 300);
        s.push_str(TraceRow::CSV_HEADER);
        s.push('\n');
        for r in &self.rows {
            s.push_str(&r.csv());
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_columns_match_header() {
        let row = TraceRow::default().csv();
        assert_eq!(
            row.split(',').count(),
            TraceRow::CSV_HEADER.split(',').count()
        );
    }
}
