//! `skyloop sweep collect`: the results of a sweep folder, aggregated per study, per
//! controller and per axis value, into `summary.json`, `sweep.csv`, `sweep.md` and figures.
//! Wall time goes to `timing.json` only, so that the same plan gives the same summary, byte
//! for byte, whether it ran here or on a cluster.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, bail};
use serde::Serialize;

use super::manifest::{Manifest, write_atomic};
use super::task::{Status, TaskResult, read_result, result_path};
use crate::figures;

/// Drawn values are grouped into this many equal-width bins per axis.
const BINS: usize = 5;

/// Over the sound runs of a group.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Stats {
    pub mean: f64,
    pub median: f64,
    /// Linear interpolation between closest ranks (NumPy's default).
    pub p95: f64,
    pub max: f64,
}

impl Stats {
    fn of(values: &[f64]) -> Option<Self> {
        if values.is_empty() {
            return None;
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        Some(Self {
            mean: values.iter().sum::<f64>() / values.len() as f64,
            median: quantile(&sorted, 0.5),
            p95: quantile(&sorted, 0.95),
            max: sorted[sorted.len() - 1],
        })
    }
}

/// The box of a box plot: min, quartiles, max.
fn quartiles(values: &[f64]) -> Option<figures::Quartiles> {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let last = *sorted.last()?;
    Some([
        sorted[0],
        quantile(&sorted, 0.25),
        quantile(&sorted, 0.5),
        quantile(&sorted, 0.75),
        last,
    ])
}

fn quantile(sorted: &[f64], p: f64) -> f64 {
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Failures {
    pub diverged: usize,
    pub nan: usize,
    pub infeasible: usize,
}

impl Failures {
    fn add(&mut self, s: Status) {
        match s {
            Status::Ok => {}
            Status::Diverged => self.diverged += 1,
            Status::Nan => self.nan += 1,
            Status::Infeasible => self.infeasible += 1,
        }
    }
    pub fn total(&self) -> usize {
        self.diverged + self.nan + self.infeasible
    }
}

/// One controller's runs in some set of tasks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    pub controller: String,
    /// Finished runs (sound and failed).
    pub runs: usize,
    pub failures: Failures,
    /// 3D RMS tracking error over the whole run, m.
    pub rms_3d_m: Option<Stats>,
    /// Largest 3D error, m.
    pub max_error_m: Option<Stats>,
    /// Control effort: RMS of the collective thrust, N.
    pub thrust_rms_n: Option<Stats>,
    /// Control effort: RMS of ‖Γ‖, N·m.
    pub torque_rms_nm: Option<Stats>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisValue {
    /// The value as written in the spec; for a drawn axis, the centre of its bin.
    pub value: serde_json::Value,
    /// A drawn axis: the bin, [low, high].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bin: Option<[f64; 2]>,
    pub controllers: Vec<Group>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisSummary {
    pub axis: String,
    pub drawn: bool,
    pub values: Vec<AxisValue>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySummary {
    pub name: String,
    pub tasks: usize,
    pub controllers: Vec<Group>,
    pub axes: Vec<AxisSummary>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepSummary {
    pub name: String,
    /// The plan's hash (the manifest's).
    pub manifest: String,
    pub tasks: usize,
    pub finished: usize,
    /// Tasks without a result yet.
    pub missing: Vec<usize>,
    pub failures: Failures,
    /// Over every study.
    pub controllers: Vec<Group>,
    pub studies: Vec<StudySummary>,
}

/// The cost of the flown tasks (wall time differs run to run, so it is not in the summary).
#[derive(Debug, Clone, Serialize)]
pub struct Timing {
    pub flown: usize,
    /// Wall time of one task (its flight, in process), s.
    pub task_wall_s: Option<Stats>,
    /// Simulated seconds of one task (the mean).
    pub task_sim_s: f64,
    /// Core-seconds of all flown tasks.
    pub cpu_s: f64,
}

/// One finished task, as `collect` reads it.
struct Row<'a> {
    study: &'a str,
    controller: &'a str,
    point: &'a BTreeMap<String, serde_json::Value>,
    result: TaskResult,
}

impl Row<'_> {
    fn rms(&self) -> Option<f64> {
        self.sound().map(|s| s.rms.xyz)
    }
    fn sound(&self) -> Option<&skyloop_logger::Summary> {
        (self.result.status == Status::Ok)
            .then_some(self.result.summary.as_ref())
            .flatten()
    }
}

/// Groups per controller, in the order the controllers first appear.
fn groups<'a>(rows: impl Iterator<Item = &'a Row<'a>> + Clone) -> Vec<Group> {
    let mut names: Vec<&str> = Vec::new();
    for r in rows.clone() {
        if !names.contains(&r.controller) {
            names.push(r.controller);
        }
    }
    names
        .into_iter()
        .map(|c| {
            let mine: Vec<&Row> = rows.clone().filter(|r| r.controller == c).collect();
            let mut failures = Failures::default();
            for r in &mine {
                failures.add(r.result.status);
            }
            let stats = |f: fn(&skyloop_logger::Summary) -> f64| {
                Stats::of(
                    &mine
                        .iter()
                        .filter_map(|r| r.sound().map(f))
                        .collect::<Vec<_>>(),
                )
            };
            Group {
                controller: c.into(),
                runs: mine.len(),
                failures,
                rms_3d_m: stats(|s| s.rms.xyz),
                max_error_m: stats(|s| s.max_error_m),
                thrust_rms_n: stats(|s| s.effort.thrust_rms_n),
                torque_rms_nm: stats(|s| s.effort.torque_rms_nm),
            }
        })
        .collect()
}

fn axis_summary(rows: &[&Row], axis: &str, drawn: bool) -> AxisSummary {
    let mut values = Vec::new();
    if drawn {
        let xs: Vec<f64> = rows
            .iter()
            .filter_map(|r| r.point.get(axis).and_then(serde_json::Value::as_f64))
            .collect();
        let (lo, hi) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        let width = (hi - lo) / BINS as f64;
        let bin_of = |x: f64| {
            if width > 0.0 {
                (((x - lo) / width) as usize).min(BINS - 1)
            } else {
                0
            }
        };
        let bins = if width > 0.0 { BINS } else { 1.min(xs.len()) };
        for b in 0..bins {
            let in_bin = rows.iter().copied().filter(|r| {
                r.point
                    .get(axis)
                    .and_then(serde_json::Value::as_f64)
                    .is_some_and(|x| bin_of(x) == b)
            });
            let edge = |k: usize| lo + k as f64 * width;
            values.push(AxisValue {
                value: serde_json::json!(0.5 * (edge(b) + edge(b + 1))),
                bin: Some([edge(b), edge(b + 1)]),
                controllers: groups(in_bin),
            });
        }
    } else {
        let mut seen: Vec<&serde_json::Value> = Vec::new();
        for r in rows {
            if let Some(v) = r.point.get(axis)
                && !seen.contains(&v)
            {
                seen.push(v);
            }
        }
        for v in seen {
            let with = rows
                .iter()
                .copied()
                .filter(|r| r.point.get(axis) == Some(v));
            values.push(AxisValue {
                value: v.clone(),
                bin: None,
                controllers: groups(with),
            });
        }
    }
    AxisSummary {
        axis: axis.into(),
        drawn,
        values,
    }
}

/// Reads every result of the plan; a result of another plan is refused, a missing one listed.
fn read_rows<'m>(m: &'m Manifest, dir: &Path) -> anyhow::Result<(Vec<Row<'m>>, Vec<usize>)> {
    let (mut rows, mut missing, mut stale) = (Vec::new(), Vec::new(), Vec::new());
    for t in &m.tasks {
        let path = result_path(dir, t.index);
        if !path.exists() {
            missing.push(t.index);
            continue;
        }
        let result = read_result(dir, t.index).with_context(|| {
            format!(
                "{} does not parse: delete it and run its task again",
                path.display()
            )
        })?;
        if result.hash != t.hash {
            stale.push(t.index);
            continue;
        }
        rows.push(Row {
            study: &t.planned.study,
            controller: &t.planned.controller,
            point: &t.planned.point,
            result,
        });
    }
    if !stale.is_empty() {
        bail!(
            "{} results in {} were flown for another plan (the manifest changed under them): tasks {}; \
             fly them again (`skyloop sweep task {} --index I`, or `skyloop sweep run`) or plan into a new folder",
            stale.len(),
            dir.display(),
            first_of(&stale, 10),
            dir.display()
        );
    }
    Ok((rows, missing))
}

/// The first `n` task indices, and `…` if there are more.
pub(super) fn first_of(indices: &[usize], n: usize) -> String {
    let mut shown: Vec<String> = indices.iter().take(n).map(usize::to_string).collect();
    if indices.len() > n {
        shown.push("…".into());
    }
    shown.join(", ")
}

fn summarize<'m>(
    m: &'m Manifest,
    dir: &Path,
) -> anyhow::Result<(SweepSummary, Timing, Vec<Row<'m>>)> {
    let (rows, missing) = read_rows(m, dir)?;
    let mut failures = Failures::default();
    for r in &rows {
        failures.add(r.result.status);
    }
    let studies = m
        .studies
        .iter()
        .map(|s| {
            let mine: Vec<&Row> = rows.iter().filter(|r| r.study == s.name).collect();
            // Each seed is its own turbulence: results by seed number mean nothing.
            let shown = |a: &&String| *a != "controller" && *a != "seed";
            let axes = s
                .grid
                .iter()
                .filter(shown)
                .map(|a| axis_summary(&mine, a, false))
                .chain(
                    s.drawn
                        .iter()
                        .filter(shown)
                        .map(|a| axis_summary(&mine, a, true)),
                )
                .collect();
            StudySummary {
                name: s.name.clone(),
                tasks: m.tasks.iter().filter(|t| t.planned.study == s.name).count(),
                controllers: groups(mine.iter().copied()),
                axes,
            }
        })
        .collect();
    let flown: Vec<&skyloop_logger::Summary> = rows
        .iter()
        .filter_map(|r| r.result.summary.as_ref())
        .collect();
    let walls: Vec<f64> = flown.iter().map(|s| s.wall_s).collect();
    let timing = Timing {
        flown: flown.len(),
        task_wall_s: Stats::of(&walls),
        task_sim_s: flown.iter().map(|s| s.sim_s).sum::<f64>() / flown.len().max(1) as f64,
        cpu_s: walls.iter().sum(),
    };
    let summary = SweepSummary {
        name: m.name.clone(),
        manifest: m.hash.clone(),
        tasks: m.tasks.len(),
        finished: rows.len(),
        missing,
        failures,
        controllers: groups(rows.iter()),
        studies,
    };
    Ok((summary, timing, rows))
}

/// Every axis name of the plan, in study order.
fn all_axes(m: &Manifest) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for s in &m.studies {
        for a in s.grid.iter().chain(&s.drawn) {
            if a != "controller" && !out.contains(&a.as_str()) {
                out.push(a);
            }
        }
    }
    out
}

fn csv(m: &Manifest, rows: &[Row]) -> String {
    let axes = all_axes(m);
    let mut s = format!(
        "index,study,controller,{}{}status,rms_3d_m,rms_3d_after_window_m,max_error_m,thrust_rms_n,torque_rms_nm,final_state_hash,task_hash\n",
        axes.join(","),
        if axes.is_empty() { "" } else { "," }
    );
    for r in rows {
        let cell = |v: &serde_json::Value| match v {
            serde_json::Value::String(s) => s.clone(),
            other => other.to_string(),
        };
        let mut cols: Vec<String> = vec![
            r.result.index.to_string(),
            r.study.into(),
            r.controller.into(),
        ];
        cols.extend(
            axes.iter()
                .map(|a| r.point.get(*a).map_or(String::new(), cell)),
        );
        cols.push(r.result.status.name().into());
        match &r.result.summary {
            Some(s) => cols.extend([
                s.rms.xyz.to_string(),
                s.rms_after_15s.xyz.to_string(),
                s.max_error_m.to_string(),
                s.effort.thrust_rms_n.to_string(),
                s.effort.torque_rms_nm.to_string(),
                s.final_state_hash.clone(),
            ]),
            None => cols.extend(std::iter::repeat_n(String::new(), 6)),
        }
        cols.push(m.tasks[r.result.index].hash.clone());
        s += &cols.join(",");
        s.push('\n');
    }
    s
}

fn cell(stats: &Option<Stats>, f: fn(&Stats) -> f64) -> String {
    stats
        .as_ref()
        .map_or("–".into(), |s| format!("{:.4}", f(s)))
}

fn value_text(v: &AxisValue) -> String {
    match (&v.bin, &v.value) {
        (Some([lo, hi]), _) => format!("{lo:.3}–{hi:.3}"),
        (None, serde_json::Value::String(s)) => s.clone(),
        (None, other) => other.to_string(),
    }
}

pub fn markdown(s: &SweepSummary) -> String {
    let mut out = format!(
        "# Sweep `{}`: {} tasks, {} finished",
        s.name, s.tasks, s.finished
    );
    if !s.missing.is_empty() {
        out += &format!(", {} missing", s.missing.len());
    }
    out += &format!(
        "; failures: {} diverged, {} NaN, {} infeasible\n\n",
        s.failures.diverged, s.failures.nan, s.failures.infeasible
    );
    let table = |groups: &[Group]| {
        let mut t = String::from(
            "| controller | runs | failed | 3D RMS mean | median | p95 | max | max error median | p95 | max |\n|---|---|---|---|---|---|---|---|---|---|\n",
        );
        for g in groups {
            t += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                g.controller,
                g.runs,
                g.failures.total(),
                cell(&g.rms_3d_m, |s| s.mean),
                cell(&g.rms_3d_m, |s| s.median),
                cell(&g.rms_3d_m, |s| s.p95),
                cell(&g.rms_3d_m, |s| s.max),
                cell(&g.max_error_m, |s| s.median),
                cell(&g.max_error_m, |s| s.p95),
                cell(&g.max_error_m, |s| s.max),
            );
        }
        t
    };
    for st in &s.studies {
        out += &format!(
            "## Study `{}` ({} tasks), m\n\n{}\n",
            st.name,
            st.tasks,
            table(&st.controllers)
        );
        for ax in &st.axes {
            out += &format!(
                "Median 3D RMS (m) by `{}`{}:\n\n| controller | {} |\n|---|{}\n",
                ax.axis,
                if ax.drawn { " (drawn, in bins)" } else { "" },
                ax.values
                    .iter()
                    .map(value_text)
                    .collect::<Vec<_>>()
                    .join(" | "),
                "---|".repeat(ax.values.len())
            );
            for g in &st.controllers {
                let cells: Vec<String> = ax
                    .values
                    .iter()
                    .map(|v| {
                        v.controllers
                            .iter()
                            .find(|c| c.controller == g.controller)
                            .map_or("–".into(), |c| cell(&c.rms_3d_m, |s| s.median))
                    })
                    .collect();
                out += &format!("| {} | {} |\n", g.controller, cells.join(" | "));
            }
            out += "\n";
        }
    }
    out
}

/// File names of an axis' figure: dots of configuration keys become `-`.
fn stem(study: &str, axis: &str) -> String {
    format!("{study}_{}", axis.replace('.', "-"))
}

fn write_figures(s: &SweepSummary, rows: &[Row], dir: &Path) -> anyhow::Result<()> {
    for st in &s.studies {
        let mine: Vec<&Row> = rows.iter().filter(|r| r.study == st.name).collect();
        let boxes: Vec<(String, Option<figures::Quartiles>)> = st
            .controllers
            .iter()
            .map(|g| {
                let v: Vec<f64> = mine
                    .iter()
                    .filter(|r| r.controller == g.controller)
                    .filter_map(|r| r.rms())
                    .collect();
                (g.controller.clone(), quartiles(&v))
            })
            .collect();
        figures::box_plot(
            &dir.join(format!("{}_box", st.name)),
            &format!("{}: 3D RMS per controller ({} tasks)", st.name, st.tasks),
            "3D RMS error (m)",
            &boxes,
        )?;
        for ax in &st.axes {
            let title = format!("{}: 3D RMS against {}", st.name, ax.axis);
            let label = super::spec::axis_label(&ax.axis);
            let path = dir.join(stem(&st.name, &ax.axis));
            if ax.drawn {
                let series: Vec<(String, Vec<(f64, f64)>)> = st
                    .controllers
                    .iter()
                    .map(|g| {
                        let pts = mine
                            .iter()
                            .filter(|r| r.controller == g.controller)
                            .filter_map(|r| Some((r.point.get(&ax.axis)?.as_f64()?, r.rms()?)))
                            .collect();
                        (g.controller.clone(), pts)
                    })
                    .collect();
                figures::scatter_plot(&path, &title, &label, "3D RMS error (m)", &series)?;
                continue;
            }
            let numeric = ax.values.iter().all(|v| v.value.is_number());
            let labels: Vec<String> = ax.values.iter().map(value_text).collect();
            let series: Vec<(String, Vec<(f64, f64)>)> = st
                .controllers
                .iter()
                .map(|g| {
                    let pts = ax
                        .values
                        .iter()
                        .enumerate()
                        .filter_map(|(i, v)| {
                            let x = if numeric { v.value.as_f64()? } else { i as f64 };
                            let c = v
                                .controllers
                                .iter()
                                .find(|c| c.controller == g.controller)?;
                            Some((x, c.rms_3d_m.as_ref()?.median))
                        })
                        .collect();
                    (g.controller.clone(), pts)
                })
                .collect();
            figures::line_plot(
                &path,
                &title,
                &label,
                "median 3D RMS error (m)",
                (!numeric).then_some(labels.as_slice()),
                &series,
            )?;
        }
    }
    Ok(())
}

/// `skyloop sweep collect`: writes summary.json, timing.json, sweep.csv, sweep.md and
/// figures/ into the sweep folder and returns the summary.
pub fn command(dir: &Path) -> anyhow::Result<(SweepSummary, Timing)> {
    let m = Manifest::read(dir)?;
    let (summary, timing, rows) = summarize(&m, dir)?;
    write_atomic(
        &dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    write_atomic(
        &dir.join("timing.json"),
        serde_json::to_string_pretty(&timing)?.as_bytes(),
    )?;
    write_atomic(&dir.join("sweep.csv"), csv(&m, &rows).as_bytes())?;
    write_atomic(&dir.join("sweep.md"), markdown(&summary).as_bytes())?;
    if !rows.is_empty() {
        write_figures(&summary, &rows, &dir.join("figures"))?;
    }
    Ok((summary, timing))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_interpolate_between_closest_ranks() {
        let s = Stats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert_eq!((s.mean, s.median, s.max), (2.5, 2.5, 4.0));
        // NumPy: np.percentile([1, 2, 3, 4], 95) = 3.85.
        assert!((s.p95 - 3.85).abs() < 1e-12, "{}", s.p95);
        let one = Stats::of(&[0.07]).unwrap();
        assert_eq!((one.median, one.p95, one.max), (0.07, 0.07, 0.07));
        assert!(Stats::of(&[]).is_none());
        let q = quartiles(&[5.0, 1.0, 3.0]).unwrap();
        assert_eq!(q, [1.0, 2.0, 3.0, 4.0, 5.0]);
    }
}
