//! Figures 3–8 of the paper and sweep plots, each written as SVG and PNG.
//!
//! Text is laid out (and, in the PNG, rasterised) with Noto Sans embedded from the
//! `ttf-noto-sans` crate and registered with plotters' ab_glyph font table, so no system
//! font is needed. Controllers are solid coloured curves; the reference is dashed black.

mod draw;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use skyloop_logger::{Trace, TraceRow};

use draw::save;

/// Tableau 10: distinguishable, and readable in greyscale print.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];
/// At most this many points per curve (traces are long; SVG size grows with points).
const MAX_POINTS: usize = 4000;
const FONT: &str = "sans-serif";

/// How a curve is drawn.
#[derive(Clone, Copy, PartialEq)]
enum Stroke {
    Solid,
    Dashed,
    /// Points, unjoined (one per run of a sweep).
    Dots,
}

/// One curve: a controller's (solid, coloured) or the reference (dashed, black).
struct Curve<P = (f64, f64)> {
    name: String,
    color: RGBColor,
    stroke: Stroke,
    points: Vec<P>,
}

impl<P> Curve<P> {
    fn run(i: usize, name: &str, points: Vec<P>) -> Self {
        Self {
            name: name.to_owned(),
            color: PALETTE[i % PALETTE.len()],
            stroke: Stroke::Solid,
            points,
        }
    }
    fn reference(name: &str, points: Vec<P>) -> Self {
        Self {
            name: name.to_owned(),
            color: BLACK,
            stroke: Stroke::Dashed,
            points,
        }
    }
}

/// One set of axes.
struct Panel {
    title: String,
    x_label: String,
    y_label: String,
    curves: Vec<Curve>,
    /// The same span on both axes (the top view; the panel is near square).
    equal: bool,
    /// Categories at x = 0, 1, …, named instead of numbered.
    categories: Option<Vec<String>>,
}

// A figure is built once and drawn twice: the size of its biggest variant costs nothing.
#[allow(clippy::large_enum_variant)]
enum Figure {
    /// Panels on a grid, filled row by row; the legend goes in the first panel.
    Grid {
        title: String,
        cols: usize,
        panels: Vec<Panel>,
    },
    /// One box per name: quartiles, whiskers to the extremes.
    Boxes {
        title: String,
        y_label: String,
        boxes: Vec<(String, Option<Quartiles>)>,
    },
    /// Fig 3: 3D view (left), top view and wind (right).
    Trajectory {
        title: String,
        paths: Vec<Curve<[f64; 3]>>,
        top: Panel,
        wind: Panel,
    },
}

// ---- public API ----

/// Writes Figs 3–8 of the paper for all given runs (one curve per controller, the reference
/// dashed/black), each as SVG and PNG, into `dir`; returns the written paths.
///
/// The reference (position, velocity) is taken from the first run: every run of a
/// comparison flies the same mission. The desired attitude is the controller's own, so Fig 7
/// shows it only for a single run. Fig 6 leaves out runs whose estimates are identically
/// zero (controllers without a disturbance estimator).
pub fn paper_figures(runs: &[&Trace], dir: &Path) -> Result<Vec<PathBuf>> {
    let Some(first) = runs.first() else {
        bail!("no runs to plot")
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let axes = ["x", "y", "z"];
    // A panel per axis k of `get`, one curve per run, plus the reference from `reference`.
    let per_axis = |quantity: &str,
                    unit: &str,
                    get: fn(&TraceRow) -> [f64; 3],
                    reference: Option<fn(&TraceRow) -> [f64; 3]>| {
        (0..3)
            .map(|k| {
                let mut curves = runs_curves(runs, |r| get(r)[k]);
                if let Some(reference) = reference {
                    curves.push(Curve::reference(
                        "reference",
                        series(first, |r| reference(r)[k]),
                    ));
                }
                time_panel(&format!("{quantity}_{}", axes[k]), unit, curves)
            })
            .collect::<Vec<_>>()
    };

    let mut out = Vec::new();
    let mut write = |name: &str, size, fig: Figure| -> Result<()> {
        out.extend(save(&dir.join(name), size, &fig)?);
        Ok(())
    };

    write("fig3_trajectory_3d", (1400, 900), trajectory_figure(runs))?;
    let panels = per_axis("p", "m", |r| r.p, Some(|r| r.p_ref));
    write(
        "fig4_position",
        (1000, 1000),
        grid("Fig. 4: Linear positions", 1, panels),
    )?;
    let panels = per_axis("v", "m/s", |r| r.v, Some(|r| r.v_ref));
    write(
        "fig5_velocity",
        (1000, 1000),
        grid("Fig. 5: Linear velocities", 1, panels),
    )?;

    let estimates = |k: usize, translational: bool| {
        let (symbol, unit) = if translational {
            ("est. Δ_T", "m/s²")
        } else {
            ("est. Δ_R", "N·m")
        };
        let get = move |r: &TraceRow| {
            if translational {
                r.delta_t_hat[k]
            } else {
                r.delta_r_hat[k]
            }
        };
        let curves = runs
            .iter()
            .enumerate()
            .filter(|(_, t)| {
                t.rows
                    .iter()
                    .any(|r| r.delta_t_hat != [0.0; 3] || r.delta_r_hat != [0.0; 3])
            })
            .map(|(i, t)| Curve::run(i, &t.controller, series(t, get)))
            .collect();
        time_panel(&format!("{symbol},{}", axes[k]), unit, curves)
    };
    let panels = (0..3)
        .flat_map(|k| [estimates(k, true), estimates(k, false)])
        .collect();
    write(
        "fig6_disturbance_estimates",
        (1400, 1000),
        grid("Fig. 6: Disturbance estimates", 2, panels),
    )?;

    let angles = ["roll φ", "pitch θ", "yaw ψ"];
    let panels = (0..3)
        .map(|k| {
            let mut curves = runs_curves(runs, |r| r.euler[k].to_degrees());
            if runs.len() == 1 {
                curves.push(Curve::reference(
                    "desired",
                    series(first, |r| r.euler_ref[k].to_degrees()),
                ));
            }
            time_panel(angles[k], "deg", curves)
        })
        .collect();
    write(
        "fig7_attitude",
        (1000, 1000),
        grid("Fig. 7: Euler angles (ZYX)", 1, panels),
    )?;

    let mut panels = vec![time_panel(
        "thrust U_T",
        "N",
        runs_curves(runs, |r| r.thrust),
    )];
    panels.extend((0..3).map(|k| {
        time_panel(
            &format!("torque Γ_{}", axes[k]),
            "N·m",
            runs_curves(runs, |r| r.torque[k]),
        )
    }));
    write(
        "fig8_control",
        (1400, 900),
        grid("Fig. 8: Thrust and torques", 2, panels),
    )?;
    Ok(out)
}

/// A sweep's figure against one axis: one curve per name, x numbers, or with `categories`
/// x = 0, 1, … named by them. Writes `<path_stem>.svg` and `.png` and returns both paths.
pub fn line_plot<S: AsRef<str>>(
    path_stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    categories: Option<&[String]>,
    series: &[(S, Vec<(f64, f64)>)],
) -> Result<Vec<PathBuf>> {
    let panel = xy_panel(x_label, y_label, Stroke::Solid, series);
    let panel = Panel {
        categories: categories.map(<[String]>::to_vec),
        ..panel
    };
    save_in(path_stem, &grid(title, 1, vec![panel]))
}

/// Every run of a sweep as a point against a drawn axis, one colour per name.
pub fn scatter_plot<S: AsRef<str>>(
    path_stem: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(S, Vec<(f64, f64)>)],
) -> Result<Vec<PathBuf>> {
    let panel = xy_panel(x_label, y_label, Stroke::Dots, series);
    save_in(path_stem, &grid(title, 1, vec![panel]))
}

fn xy_panel<S: AsRef<str>>(
    x_label: &str,
    y_label: &str,
    stroke: Stroke,
    series: &[(S, Vec<(f64, f64)>)],
) -> Panel {
    let curves = series
        .iter()
        .enumerate()
        .map(|(i, (name, pts))| Curve {
            stroke,
            ..Curve::run(i, name.as_ref(), pts.clone())
        })
        .collect();
    Panel {
        title: String::new(),
        x_label: x_label.into(),
        y_label: y_label.into(),
        curves,
        equal: false,
        categories: None,
    }
}

/// Five figures of a box: smallest, lower quartile, median, upper quartile, largest.
pub type Quartiles = [f64; 5];

/// Box plots, one per name (a name without values gets no box).
pub fn box_plot(
    path_stem: &Path,
    title: &str,
    y_label: &str,
    boxes: &[(String, Option<Quartiles>)],
) -> Result<Vec<PathBuf>> {
    let fig = Figure::Boxes {
        title: title.into(),
        y_label: y_label.into(),
        boxes: boxes.to_vec(),
    };
    save_in(path_stem, &fig)
}

/// Draws a one-panel figure at 900 × 600 after making the folder of `path_stem`.
fn save_in(path_stem: &Path, fig: &Figure) -> Result<Vec<PathBuf>> {
    if let Some(parent) = path_stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("creating {}", parent.display()))?;
    }
    save(path_stem, (900, 600), fig)
}

// ---- building figures from traces ----

fn thinned(trace: &Trace) -> impl Iterator<Item = &TraceRow> {
    trace
        .rows
        .iter()
        .step_by(trace.rows.len().div_ceil(MAX_POINTS).max(1))
}

/// `(t, y)`, leaving out non-finite samples (a diverged run must not wreck the axes).
fn series(trace: &Trace, y: impl Fn(&TraceRow) -> f64) -> Vec<(f64, f64)> {
    thinned(trace)
        .map(|r| (r.t, y(r)))
        .filter(|p| p.1.is_finite())
        .collect()
}

fn runs_curves(runs: &[&Trace], y: impl Fn(&TraceRow) -> f64 + Copy) -> Vec<Curve> {
    runs.iter()
        .enumerate()
        .map(|(i, t)| Curve::run(i, &t.controller, series(t, y)))
        .collect()
}

fn time_panel(quantity: &str, unit: &str, curves: Vec<Curve>) -> Panel {
    Panel {
        title: String::new(),
        x_label: "t [s]".into(),
        y_label: format!("{quantity} [{unit}]"),
        curves,
        equal: false,
        categories: None,
    }
}

fn grid(title: &str, cols: usize, panels: Vec<Panel>) -> Figure {
    Figure::Grid {
        title: title.into(),
        cols,
        panels,
    }
}

fn trajectory_figure(runs: &[&Trace]) -> Figure {
    let first = runs[0];
    let points = |t: &Trace, get: fn(&TraceRow) -> [f64; 3]| {
        thinned(t)
            .map(get)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .collect()
    };
    let mut paths: Vec<_> = runs
        .iter()
        .enumerate()
        .map(|(i, t)| Curve::run(i, &t.controller, points(t, |r| r.p)))
        .collect();
    paths.push(Curve::reference("reference", points(first, |r| r.p_ref)));

    let xy = |t: &Trace, get: fn(&TraceRow) -> [f64; 3]| {
        thinned(t)
            .map(get)
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .map(|p| (p[0], p[1]))
            .collect()
    };
    let mut curves: Vec<_> = runs
        .iter()
        .enumerate()
        .map(|(i, t)| Curve::run(i, &t.controller, xy(t, |r| r.p)))
        .collect();
    curves.push(Curve::reference("reference", xy(first, |r| r.p_ref)));
    let top = Panel {
        title: "top view".into(),
        x_label: "x [m]".into(),
        y_label: "y [m]".into(),
        curves,
        equal: true,
        categories: None,
    };

    // Colours past the controllers' (5, 6, 7) so that wind is not read as a run.
    let wind = (0..3)
        .map(|k| {
            Curve::run(
                k + 5,
                ["u (x)", "v (y)", "w (z)"][k],
                series(first, |r| r.wind[k]),
            )
        })
        .collect();
    let wind = Panel {
        title: format!("wind at the vehicle ({})", first.controller),
        ..time_panel("wind", "m/s", wind)
    };
    Figure::Trajectory {
        title: "Fig. 3: Trajectory tracking in 3D".into(),
        paths,
        top,
        wind,
    }
}

// ---- drawing ----

#[cfg(test)]
mod tests {
    use super::draw::{equalize, font, range, register_font};
    use super::*;

    fn trace(controller: &str, estimator: bool) -> Trace {
        let rows = (0..500)
            .map(|k| {
                let t = 0.1 * k as f64;
                let (s, c) = (0.3 * t).sin_cos();
                let d = if estimator {
                    [0.1 * s, 0.0, -0.2]
                } else {
                    [0.0; 3]
                };
                TraceRow {
                    t,
                    p: [s, c, 2.0 + 0.1 * s],
                    p_ref: [s, c, 2.0],
                    v: [0.3 * c, -0.3 * s, 0.0],
                    euler: [0.01 * s, -0.01 * c, 0.0],
                    thrust: 6.4 + 0.1 * s,
                    torque: [1e-3 * s, 1e-3 * c, 0.0],
                    delta_t_hat: d,
                    delta_r_hat: d.map(|x| 1e-2 * x),
                    wind: [2.0, 0.1 * s, 0.0],
                    ..TraceRow::default()
                }
            })
            .collect();
        Trace {
            controller: controller.into(),
            rows,
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("skyloop-figures-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn embedded_font_rasterises_text() {
        register_font().unwrap();
        let (w, h) = (200, 60);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.draw(&Text::new("Fig. Δ_T [m/s²]", (5, 20), font(20)))
                .unwrap();
            root.present().unwrap();
        }
        let inked = buf.chunks(3).filter(|px| px[0] < 128).count();
        assert!(
            inked > 100,
            "only {inked} dark pixels: the text did not render"
        );
    }

    #[test]
    fn paper_figures_writes_svg_and_png_of_figs_3_to_8() {
        let dir = scratch("paper");
        let (a, b) = (trace("I&I-BSMC", true), trace("PID", false));
        let written = paper_figures(&[&a, &b], &dir).unwrap();
        assert_eq!(written.len(), 12);
        for fig in 3..=8 {
            let of_fig: Vec<_> = written
                .iter()
                .filter(|p| {
                    p.file_name()
                        .unwrap()
                        .to_string_lossy()
                        .starts_with(&format!("fig{fig}_"))
                })
                .collect();
            assert_eq!(of_fig.len(), 2, "fig {fig}");
        }
        for path in &written {
            let bytes = std::fs::read(path).unwrap();
            match path.extension().unwrap().to_str().unwrap() {
                "png" => assert!(bytes.starts_with(b"\x89PNG")),
                "svg" => assert!(String::from_utf8(bytes).unwrap().contains("I&amp;I-BSMC")),
                other => panic!("unexpected {other}"),
            }
        }
        assert!(paper_figures(&[], &dir).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn sweep_figures_write_both_formats() {
        let dir = scratch("sweep");
        let series = [
            (
                "RMS 3D".to_string(),
                vec![(0.0, 0.3), (1.0, 0.2), (2.0, 0.25)],
            ),
            ("flat".to_string(), vec![(0.0, 1.0), (2.0, 1.0)]),
        ];
        let names = ["light", "moderate", "severe"].map(String::from);
        let mut written = line_plot(
            &dir.join("sweep"),
            "Sweep",
            "width [-]",
            "RMS [m]",
            None,
            &series,
        )
        .unwrap();
        assert_eq!(written, [dir.join("sweep.svg"), dir.join("sweep.png")]);
        written.extend(
            line_plot(
                &dir.join("cat"),
                "Sweep",
                "W20",
                "RMS [m]",
                Some(&names),
                &series,
            )
            .unwrap(),
        );
        written
            .extend(scatter_plot(&dir.join("dots"), "Draws", "m̂/m", "RMS [m]", &series).unwrap());
        let boxes = [
            ("iibsmc".to_string(), Some([0.1, 0.14, 0.17, 0.25, 0.4])),
            ("pid".to_string(), Some([0.3; 5])),
            ("none".to_string(), None),
        ];
        written.extend(box_plot(&dir.join("box"), "Boxes", "RMS [m]", &boxes).unwrap());
        assert_eq!(written.len(), 8);
        assert!(
            written
                .iter()
                .all(|p| std::fs::metadata(p).unwrap().len() > 1000)
        );
        let svg = std::fs::read_to_string(dir.join("cat.svg")).unwrap();
        assert!(
            svg.contains("moderate") && svg.contains("severe"),
            "category names are drawn"
        );
        let svg = std::fs::read_to_string(dir.join("box.svg")).unwrap();
        assert!(
            svg.contains("iibsmc") && svg.contains("pid"),
            "box names are drawn"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn ranges_are_never_empty() {
        assert_eq!(range([].into_iter()), (-1.0, 1.0));
        let (lo, hi) = range([2.0, 2.0, f64::NAN].into_iter());
        assert!(lo < 2.0 && hi > 2.0);
        let (mut a, mut b) = ((0.0, 1.0), (0.0, 4.0));
        equalize(&mut a, &mut b);
        assert_eq!((a, b), ((-1.5, 2.5), (0.0, 4.0)));
    }
}
