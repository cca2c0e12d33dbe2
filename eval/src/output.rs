//! What runs print: summaries as text, progress bars.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use skyloop_logger::Summary;

/// A bar over 1000 steps on stderr; hidden when `quiet` (JSON output) or stderr is not a terminal.
pub fn progress_bar(label: &str, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(1000);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>14} [{bar:40}] {percent:>3}% {elapsed_precise} {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}

pub fn summary_text(s: &Summary) -> String {
    let rtf = if s.wall_s > 0.0 {
        s.sim_s / s.wall_s
    } else {
        f64::INFINITY
    };
    let row = |name: &str, r: &skyloop_logger::Rms| {
        format!(
            "  {name:<12} {:>9.4} {:>9.4} {:>9.4} {:>9.4}\n",
            r.x, r.y, r.z, r.xyz
        )
    };
    let mut out = format!(
        "controller {}  (seed {}, {} steps, {:.1} s simulated in {:.2} s: {:.0}x real time)\n",
        s.controller, s.seed, s.steps, s.sim_s, s.wall_s, rtf
    );
    out += &format!(
        "  {:<12} {:>9} {:>9} {:>9} {:>9}\n",
        "RMS error m", "x", "y", "z", "3D"
    );
    out += &row("whole run", &s.rms);
    out += &row(
        &format!("after {} s", s.rms_window_start_s),
        &s.rms_after_15s,
    );
    out += &format!(
        "  max error {:.4} m (after {} s: {:.4} m)\n",
        s.max_error_m, s.rms_window_start_s, s.max_error_after_15s_m
    );
    out += &if s.effort.thrust_rms_n.is_nan() && s.effort.torque_rms_nm.is_nan() {
        "  effort: none on the ground (the vehicle's own attitude law drives its motors)\n".into()
    } else {
        format!(
            "  effort: thrust RMS {:.3} N, torque RMS {:.5} N·m\n",
            s.effort.thrust_rms_n, s.effort.torque_rms_nm
        )
    };
    out += &format!(
        "  final state hash {}\n  reading: {}\n",
        s.final_state_hash, s.reading
    );
    if let Some(e) = non_finite_error(s) {
        out += &format!("  FAILED: {e}\n");
    }
    for (topic, l) in &s.log_lost {
        out += &format!(
            "  LOG LOST {topic}: {} ticks ({} overflowed, {} unwritten), the first at tick {}\n",
            l.ticks_lost(),
            l.overflowed,
            l.unwritten,
            l.ticks.first().map_or(0, |r| r[0])
        );
    }
    out
}

/// Why a run whose summary is `s` failed although it ran to its end: its controller's output
/// was not finite at some tick. `None` for a sound run.
pub fn non_finite_error(s: &Summary) -> Option<String> {
    let n = &s.non_finite_output;
    n.first_s.map(|t| {
        format!(
            "the controller's output was not finite (NaN or infinity) at {} ticks, the first at t = {t:.3} s; the plant flew them with motors off",
            n.ticks
        )
    })
}

/// A bar over `total` items (a sweep's tasks) with the rate and the time left; hidden like
/// [`progress_bar`].
pub fn count_bar(label: &str, total: u64, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::new(total);
    if quiet {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix:>14} [{bar:40}] {pos}/{len} tasks, {per_sec}, {eta} left {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(label.to_string());
    bar
}
