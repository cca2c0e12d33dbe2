//! `skyloop sweep`: how the results depend on what the paper leaves open (docs/paper-notes.md (f), (m), (p)).

use std::path::Path;

use anyhow::Context;
use serde::Serialize;
use skyloop_types::{Config, ControllerKind, W20_LIGHT_KT, W20_MODERATE_KT, W20_SEVERE_KT};

use crate::sim::{Job, run_batch};

/// Boundary-layer widths w of tanh(s/w) for I&I-BSMC.
pub const BOUNDARY_LAYERS: [f64; 6] = [0.05, 0.1, 0.25, 0.5, 1.0, 2.0];
/// Model mass factors m̂/m after the fault time: −30 % to +30 %.
pub const MASS_FACTORS: [f64; 7] = [0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3];
/// Turbulence intensities (W20, kt).
pub const TURBULENCE: [(&str, f64); 3] = [
    ("light", W20_LIGHT_KT),
    ("moderate", W20_MODERATE_KT),
    ("severe", W20_SEVERE_KT),
];

#[derive(Serialize)]
pub struct Point {
    pub controller: String,
    pub x: f64,
    pub rms_xyz: f64,
    pub rms_after_15s_xyz: f64,
}

#[derive(Serialize)]
pub struct Sweep {
    pub name: String,
    pub x_label: String,
    pub points: Vec<Point>,
}

fn sweep(
    name: &str,
    x_label: &str,
    base: &Config,
    kinds: &[ControllerKind],
    xs: &[f64],
    set: impl Fn(&mut Config, f64),
    quiet: bool,
) -> anyhow::Result<Sweep> {
    let mut jobs = Vec::new();
    for &kind in kinds {
        for &x in xs {
            let mut cfg = base.clone();
            set(&mut cfg, x);
            jobs.push(Job {
                label: format!("{name} {kind} {x}"),
                cfg,
                kind,
            });
        }
    }
    let results = run_batch(jobs, quiet)?;
    let points = results
        .iter()
        .zip(kinds.iter().flat_map(|k| xs.iter().map(move |x| (k, *x))))
        .map(|(r, (k, x))| Point {
            controller: k.name().into(),
            x,
            rms_xyz: r.summary.rms.xyz,
            rms_after_15s_xyz: r.summary.rms_after_15s.xyz,
        })
        .collect();
    Ok(Sweep {
        name: name.into(),
        x_label: x_label.into(),
        points,
    })
}

impl Sweep {
    /// The controllers swept, in run order.
    fn controllers(&self) -> Vec<&str> {
        let mut names: Vec<&str> = self.points.iter().map(|p| p.controller.as_str()).collect();
        names.dedup();
        names
    }
}

pub fn run_all(base: &Config, quiet: bool) -> anyhow::Result<Vec<Sweep>> {
    let all = &ControllerKind::ALL;
    Ok(vec![
        sweep(
            "boundary_layer",
            "boundary-layer width w",
            base,
            &[ControllerKind::Iibsmc],
            &BOUNDARY_LAYERS,
            |c, w| c.controllers.iibsmc.position.boundary_layer = w,
            quiet,
        )?,
        sweep(
            "mass_error",
            "model mass factor m̂/m after 15 s",
            base,
            all,
            &MASS_FACTORS,
            |c, f| c.scenario.model_error.mass_factor = f,
            quiet,
        )?,
        sweep(
            "turbulence",
            "W20 (kt)",
            base,
            all,
            &TURBULENCE.map(|t| t.1),
            |c, w| c.wind.w20_kt = w,
            quiet,
        )?,
    ])
}

pub fn markdown(sweeps: &[Sweep]) -> String {
    let mut s = String::new();
    for sw in sweeps {
        let mut xs: Vec<f64> = sw.points.iter().map(|p| p.x).collect();
        xs.sort_by(f64::total_cmp);
        xs.dedup();
        let names = sw.controllers();
        s += &format!(
            "### {} (3D RMS, m, whole run)\n\n| controller | {} |\n|---|{}\n",
            sw.name,
            xs.iter()
                .map(|x| format!("{}", x))
                .collect::<Vec<_>>()
                .join(" | "),
            "---|".repeat(xs.len())
        );
        for n in &names {
            let cells: Vec<String> = xs
                .iter()
                .map(|x| {
                    sw.points
                        .iter()
                        .find(|p| p.controller == *n && p.x == *x)
                        .map_or("–".into(), |p| format!("{:.4}", p.rms_xyz))
                })
                .collect();
            s += &format!("| {n} | {} |\n", cells.join(" | "));
        }
        s += "\n";
    }
    s
}

pub fn command(cfg: anyhow::Result<Config>, out: &Path, json: bool) -> anyhow::Result<()> {
    let cfg = cfg?;
    let sweeps = run_all(&cfg, json)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("sweep.md"), markdown(&sweeps))?;
    std::fs::write(
        out.join("sweep.json"),
        serde_json::to_string_pretty(&sweeps)?,
    )?;
    for sw in &sweeps {
        let names = sw.controllers();
        let series: Vec<(&str, Vec<(f64, f64)>)> = names
            .iter()
            .map(|n| {
                (
                    *n,
                    sw.points
                        .iter()
                        .filter(|p| p.controller == *n)
                        .map(|p| (p.x, p.rms_xyz))
                        .collect(),
                )
            })
            .collect();
        crate::figures::line_plot(
            &out.join(&sw.name),
            &sw.name.replace('_', " "),
            &sw.x_label,
            "3D RMS error (m)",
            &series,
        )?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&sweeps)?);
    } else {
        print!("{}", markdown(&sweeps));
        println!("wrote {}", out.display());
    }
    Ok(())
}
