//! `skyloop suite`: every law over a fixed suite of scenarios where a vehicle is pushed
//! (`eval/sweeps/suite.toml`: turbulence, model errors, aggressive trajectories, the rotor
//! profile), each over several seeds, flown on all cores as a sweep and summarised in one table.

use std::path::Path;

use anyhow::Context;
use serde::Serialize;
use skyloop_types::Config;

use crate::sweep::{self, collect::Stats, spec::Spec};

/// The suite, one study per scenario.
pub const SPEC: &str = include_str!("../sweeps/suite.toml");

/// One law on one scenario, over the seeds.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub scenario: String,
    pub controller: String,
    pub runs: usize,
    pub failures: usize,
    /// Mean over the sound runs of the whole-run 3D RMS error, m.
    pub rms_3d_m: Option<f64>,
    /// Largest 3D error of any run, m.
    pub max_error_m: Option<f64>,
    /// Mean thrust RMS, N, and torque RMS, N·m.
    pub thrust_rms_n: Option<f64>,
    pub torque_rms_nm: Option<f64>,
    /// `rms_3d_m` over the scenario's best.
    pub vs_best: Option<f64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Scenario {
    pub name: String,
    /// Peak acceleration of the reference, m/s².
    pub peak_accel_mps2: f64,
    /// The law with the least mean 3D RMS error among those without failures.
    pub best: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Suite {
    pub seeds: usize,
    pub scenarios: Vec<Scenario>,
    pub rows: Vec<Row>,
}

/// Flies the suite with `seeds` seeds per case into `out` (its earlier results are removed:
/// a suite measures the code as it is now).
pub fn run(
    out: &Path,
    binary: &Path,
    seeds: usize,
    jobs: usize,
    quiet: bool,
) -> anyhow::Result<Suite> {
    anyhow::ensure!(seeds >= 1, "--seeds 0 flies nothing: it must be >= 1");
    let mut spec = Spec::parse(SPEC, "the embedded eval/sweeps/suite.toml")?;
    let seed_axis: toml::Table = toml::from_str(&format!("first = 1\ncount = {seeds}"))?;
    for s in &mut spec.studies {
        s.axes
            .insert("seed".into(), toml::Value::Table(seed_axis.clone()));
    }
    let results = out.join(sweep::manifest::RESULTS);
    if results.exists() {
        std::fs::remove_dir_all(&results)
            .with_context(|| format!("removing {}", results.display()))?;
    }
    let base = Config::default();
    let (summary, _) = sweep::run_local(&spec, base.clone(), out, binary, true, jobs, quiet)?;
    let mean = |s: &Option<Stats>| s.as_ref().map(|s| s.mean);
    let mut scenarios = Vec::new();
    let mut rows = Vec::new();
    for (study, spec) in summary.studies.iter().zip(&spec.studies) {
        let demand = skyloop_mission::feasibility::demand(&spec.config(&base)?);
        let sound = study
            .controllers
            .iter()
            .filter(|g| g.failures.total() == 0)
            .filter_map(|g| Some((g, mean(&g.rms_3d_m)?)));
        let best = sound.min_by(|a, b| a.1.total_cmp(&b.1));
        for g in &study.controllers {
            let rms = mean(&g.rms_3d_m);
            rows.push(Row {
                scenario: study.name.clone(),
                controller: g.controller.clone(),
                runs: g.runs,
                failures: g.failures.total(),
                rms_3d_m: rms,
                max_error_m: g.max_error_m.as_ref().map(|s| s.max),
                thrust_rms_n: mean(&g.thrust_rms_n),
                torque_rms_nm: mean(&g.torque_rms_nm),
                vs_best: rms.zip(best.map(|b| b.1)).map(|(r, b)| r / b),
            });
        }
        scenarios.push(Scenario {
            name: study.name.clone(),
            peak_accel_mps2: demand.accel_mps2.value,
            best: best.map(|b| b.0.controller.clone()),
        });
    }
    let suite = Suite {
        seeds,
        scenarios,
        rows,
    };
    std::fs::write(out.join("suite.md"), markdown(&suite))?;
    std::fs::write(
        out.join("suite.json"),
        serde_json::to_string_pretty(&suite)?,
    )?;
    figure(&suite, out)?;
    Ok(suite)
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".into(), |v| format!("{v:.digits$}"))
}

/// The long table (every law on every scenario), then the matrix of mean 3D RMS.
pub fn markdown(s: &Suite) -> String {
    let mut out = String::from(
        "| scenario | law | runs | failed | 3D RMS mean (m) | × best | max error (m) | thrust RMS (N) | torque RMS (N·m) |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &s.rows {
        out += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.scenario,
            r.controller,
            r.runs,
            r.failures,
            cell(r.rms_3d_m, 4),
            cell(r.vs_best, 2),
            cell(r.max_error_m, 3),
            cell(r.thrust_rms_n, 3),
            cell(r.torque_rms_nm, 5),
        );
    }
    let laws: Vec<&str> = s
        .rows
        .iter()
        .filter(|r| r.scenario == s.scenarios[0].name)
        .map(|r| r.controller.as_str())
        .collect();
    out += &format!(
        "\nMean 3D RMS error (m) over {} seeds; the best of each scenario in bold:\n\n| scenario | peak ref. accel. (m/s²) | {} |\n|---|---|{}\n",
        s.seeds,
        laws.join(" | "),
        "---|".repeat(laws.len())
    );
    for sc in &s.scenarios {
        let cells: Vec<String> = laws
            .iter()
            .map(|law| {
                let r = s
                    .rows
                    .iter()
                    .find(|r| r.scenario == sc.name && r.controller == *law);
                let text = cell(r.and_then(|r| r.rms_3d_m), 4);
                let failed = r.is_some_and(|r| r.failures > 0);
                match (sc.best.as_deref() == Some(*law), failed) {
                    (true, _) => format!("**{text}**"),
                    (false, true) => format!("{text} ({} failed)", r.expect("found").failures),
                    _ => text,
                }
            })
            .collect();
        out += &format!(
            "| {} | {:.2} | {} |\n",
            sc.name,
            sc.peak_accel_mps2,
            cells.join(" | ")
        );
    }
    out
}

/// Mean 3D RMS per law across the scenarios.
fn figure(s: &Suite, out: &Path) -> anyhow::Result<()> {
    let names: Vec<String> = s.scenarios.iter().map(|sc| sc.name.clone()).collect();
    let mut laws: Vec<&str> = Vec::new();
    for r in &s.rows {
        if !laws.contains(&r.controller.as_str()) {
            laws.push(&r.controller);
        }
    }
    let series: Vec<(&str, Vec<(f64, f64)>)> = laws
        .iter()
        .map(|law| {
            let pts = names
                .iter()
                .enumerate()
                .filter_map(|(i, sc)| {
                    let r = s
                        .rows
                        .iter()
                        .find(|r| &r.scenario == sc && r.controller == *law)?;
                    Some((i as f64, r.rms_3d_m?))
                })
                .collect();
            (*law, pts)
        })
        .collect();
    crate::figures::line_plot(
        &out.join("figures").join("suite"),
        &format!("The scenario suite: mean 3D RMS over {} seeds", s.seeds),
        "scenario",
        "mean 3D RMS error (m)",
        Some(&names),
        &series,
    )?;
    Ok(())
}
