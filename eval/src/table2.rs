//! `skyloop table2`: every controller on the same scenario and seed, beside the paper's Table II.

use std::path::PathBuf;

use anyhow::Context;
use serde::Serialize;
use skyloop_control::laws;
use skyloop_logger::{Rms, Summary};
use skyloop_types::Config;

use crate::sim::{Job, run_batch};

/// Table II of the paper: RMS x, y, z, 3D (m).
pub const PAPER: [(&str, Rms); 4] = [
    (
        "iibsmc",
        Rms {
            x: 0.0544,
            y: 0.016,
            z: 0.179,
            xyz: 0.203,
        },
    ),
    (
        "qism",
        Rms {
            x: 0.23,
            y: 0.046,
            z: 0.585,
            xyz: 0.628,
        },
    ),
    (
        "pid",
        Rms {
            x: 0.28,
            y: 0.272,
            z: 0.34,
            xyz: 0.507,
        },
    ),
    (
        "rabc",
        Rms {
            x: 0.868,
            y: 0.112,
            z: 0.857,
            xyz: 1.225,
        },
    ),
];

/// The paper's claimed ordering by 3D RMS, best first.
pub const PAPER_ORDER: [&str; 4] = ["iibsmc", "pid", "qism", "rabc"];

/// One row: the run's summary, with `name` (the controller) first for consumers of the JSON.
#[derive(Serialize)]
pub struct Row {
    pub name: String,
    #[serde(flatten)]
    pub summary: Summary,
}

impl std::ops::Deref for Row {
    type Target = Summary;
    fn deref(&self) -> &Summary {
        &self.summary
    }
}

#[derive(Serialize)]
pub struct Table {
    pub controllers: Vec<Row>,
    /// Whether the paper's ordering I&I-BSMC < PID < QISM < RABC holds for our 3D RMS (whole run).
    pub paper_ordering_holds: bool,
    pub reading: String,
}

pub fn paper_row(name: &str) -> Option<Rms> {
    PAPER.iter().find(|(n, _)| *n == name).map(|(_, r)| *r)
}

pub fn build(cfg: &Config, quiet: bool) -> anyhow::Result<(Table, Vec<crate::sim::SimResult>)> {
    let jobs = laws::ALL
        .iter()
        .map(|&law| Job {
            label: law.name.into(),
            cfg: cfg.clone(),
            law,
        })
        .collect();
    let results = run_batch(jobs, quiet)?;
    let controllers: Vec<Row> = results
        .iter()
        .map(|r| Row {
            name: r.summary.controller.clone(),
            summary: r.summary.clone(),
        })
        .collect();
    let rms_of = |n: &str| {
        controllers
            .iter()
            .find(|s| s.controller == n)
            .map(|s| s.rms.xyz)
            .unwrap_or(f64::NAN)
    };
    let paper_ordering_holds = PAPER_ORDER.windows(2).all(|w| rms_of(w[0]) < rms_of(w[1]));
    Ok((
        Table {
            controllers,
            paper_ordering_holds,
            reading: skyloop_logger::reading(cfg),
        },
        results,
    ))
}

pub fn markdown(t: &Table) -> String {
    let mut s = String::from(
        "| Controller | RMS x (ours / paper) | RMS y | RMS z | RMS 3D | RMS 3D after 15 s | max error |\n|---|---|---|---|---|---|---|\n",
    );
    for c in &t.controllers {
        let paper = paper_row(&c.controller);
        let cell = |ours: f64, theirs: Option<f64>| match theirs {
            Some(p) => format!("{ours:.4} / {p}"),
            None => format!("{ours:.4} / –"),
        };
        s += &format!(
            "| {} | {} | {} | {} | {} | {:.4} | {:.3} |\n",
            c.controller,
            cell(c.rms.x, paper.map(|p| p.x)),
            cell(c.rms.y, paper.map(|p| p.y)),
            cell(c.rms.z, paper.map(|p| p.z)),
            cell(c.rms.xyz, paper.map(|p| p.xyz)),
            c.rms_after_15s.xyz,
            c.max_error_m
        );
    }
    let by = |n: &str| {
        t.controllers
            .iter()
            .find(|c| c.controller == n)
            .map(|c| c.rms.xyz)
            .unwrap_or(f64::NAN)
    };
    let mut measured: Vec<(&str, f64)> = t
        .controllers
        .iter()
        .map(|c| (c.controller.as_str(), c.rms.xyz))
        .collect();
    measured.sort_by(|a, b| a.1.total_cmp(&b.1));
    let measured = measured
        .iter()
        .map(|(n, r)| format!("{n} {r:.4}"))
        .collect::<Vec<_>>()
        .join(" < ");
    s += &format!(
        "\nThe paper's ordering by 3D RMS, iibsmc < pid < qism < rabc, {} here. Measured: {measured}.\n",
        if t.paper_ordering_holds {
            "holds"
        } else {
            "does NOT hold"
        }
    );
    let ii = by("iibsmc");
    for other in ["pid", "qism", "rabc", "geometric", "iibsmc-pid", "indi"] {
        s += &format!("- {other}: {:.2}x the 3D RMS of iibsmc\n", by(other) / ii);
    }
    s += &format!("\nReading: {}\n", t.reading);
    s
}

pub fn command(
    cfg: anyhow::Result<Config>,
    out: Option<PathBuf>,
    json: bool,
) -> anyhow::Result<()> {
    let cfg = cfg?;
    let (table, results) = build(&cfg, json)?;
    if let Some(dir) = &out {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        std::fs::write(dir.join("table2.md"), markdown(&table))?;
        std::fs::write(
            dir.join("table2.json"),
            serde_json::to_string_pretty(&table)?,
        )?;
        for r in &results {
            r.write(dir, &cfg)?;
        }
        let traces: Vec<_> = results.iter().map(|r| &r.trace).collect();
        crate::figures::paper_figures(&traces, dir)?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&table)?);
    } else {
        print!("{}", markdown(&table));
        if let Some(dir) = &out {
            println!("\nwrote {}", dir.display());
        }
    }
    Ok(())
}
