//! Figures 3–8 of the paper and sweep plots, each written as SVG and PNG.
//!
//! Text is laid out (and, in the PNG, rasterised) with Noto Sans embedded from the
//! `ttf-noto-sans` crate and registered with plotters' ab_glyph font table, so no system
//! font is needed. Controllers are solid coloured curves; the reference is dashed black.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, bail};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use skyloop_logger::{Trace, TraceRow};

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

/// Registers the embedded font once; every plotters text style names `FONT`.
fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, ttf_noto_sans::REGULAR).is_ok()
    });
    if ok {
        Ok(())
    } else {
        bail!("the embedded Noto Sans font failed to parse")
    }
}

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

/// Draws `fig` as `<stem>.svg` and `<stem>.png`.
fn save(stem: &Path, size: (u32, u32), fig: &Figure) -> Result<Vec<PathBuf>> {
    register_font()?;
    let with_ext = |ext| {
        let mut name = stem
            .file_name()
            .ok_or_else(|| anyhow!("{} has no file name", stem.display()))?
            .to_owned();
        name.push(ext);
        Ok::<_, anyhow::Error>(stem.with_file_name(name))
    };
    let (svg, png) = (with_ext(".svg")?, with_ext(".png")?);
    let context = |p: &Path| format!("drawing {}", p.display());
    fig.draw(SVGBackend::new(&svg, size).into_drawing_area())
        .with_context(|| context(&svg))?;
    fig.draw(BitMapBackend::new(&png, size).into_drawing_area())
        .with_context(|| context(&png))?;
    Ok(vec![svg, png])
}

fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// `[lo, hi]` of finite values with a 5 % margin; never empty.
fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return (-1.0, 1.0);
    }
    let pad = if hi - lo > 1e-12 * (hi.abs() + lo.abs()).max(1e-300) {
        0.05 * (hi - lo)
    } else {
        0.1 * hi.abs().max(1e-3)
    };
    (lo - pad, hi + pad)
}

/// Widens the narrower of two ranges so both have the same span (equal axis scale).
fn equalize(a: &mut (f64, f64), b: &mut (f64, f64)) {
    let span = (a.1 - a.0).max(b.1 - b.0);
    for r in [a, b] {
        let mid = 0.5 * (r.0 + r.1);
        *r = (mid - 0.5 * span, mid + 0.5 * span);
    }
}

impl Figure {
    fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
    where
        DB::ErrorType: 'static,
    {
        root.fill(&WHITE)?;
        match self {
            Figure::Grid {
                title,
                cols,
                panels,
            } => {
                let body = root.titled(title, font(26))?;
                let rows = panels.len().div_ceil(*cols);
                for (i, (panel, area)) in panels
                    .iter()
                    .zip(body.split_evenly((rows, *cols)))
                    .enumerate()
                {
                    draw_panel(&area, panel, i == 0)?;
                }
            }
            Figure::Boxes {
                title,
                y_label,
                boxes,
            } => draw_boxes(&root.titled(title, font(26))?, y_label, boxes)?,
            Figure::Trajectory {
                title,
                paths,
                top,
                wind,
            } => {
                let body = root.titled(title, font(26))?;
                let (left, right) = body.split_horizontally(body.dim_in_pixel().0 * 3 / 5);
                draw_3d(&left, paths)?;
                let (upper, lower) = right.split_vertically(right.dim_in_pixel().1 * 3 / 5);
                draw_panel(&upper, top, false)?;
                draw_panel(&lower, wind, true)?;
            }
        }
        root.present()?;
        Ok(())
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    legend: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let all = || panel.curves.iter().flat_map(|c| c.points.iter());
    let (mut xr, mut yr) = (range(all().map(|p| p.0)), range(all().map(|p| p.1)));
    if panel.equal {
        equalize(&mut xr, &mut yr);
    }
    if let Some(names) = &panel.categories {
        xr = (-0.5, names.len() as f64 - 0.5);
    }
    // Only at whole x, the categories' places, is there a name to write.
    let category = |x: &f64| {
        let names = panel.categories.as_deref().unwrap_or_default();
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            names.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70);
    if !panel.title.is_empty() {
        builder.caption(&panel.title, font(18));
    }
    let mut chart = builder.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    let mut mesh = chart.configure_mesh();
    if let Some(names) = &panel.categories {
        mesh.x_labels(names.len() + 1).x_label_formatter(&category);
    }
    mesh.x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .axis_desc_style(font(16))
        .label_style(font(13))
        .max_light_lines(4)
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    for c in &panel.curves {
        let style = c.color.stroke_width(2);
        let pts = c.points.iter().copied();
        let drawn = match c.stroke {
            Stroke::Dashed => chart.draw_series(DashedLineSeries::new(pts, 8, 5, style))?,
            Stroke::Solid => chart.draw_series(LineSeries::new(pts, style))?,
            Stroke::Dots => {
                chart.draw_series(pts.map(|p| Circle::new(p, 3, c.color.mix(0.6).filled())))?
            }
        };
        let (color, stroke) = (c.color, c.stroke);
        drawn
            .label(&c.name)
            .legend(move |(x, y)| legend_path(x, y, color, stroke));
    }
    if legend && !panel.curves.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK.mix(0.4))
            .label_font(font(14))
            .draw()?;
    }
    Ok(())
}

/// The legend's sample: a line, solid or dashed (the reference), or a dot.
fn legend_path<DB: DrawingBackend>(
    x: i32,
    y: i32,
    color: RGBColor,
    stroke: Stroke,
) -> DynElement<'static, DB, (i32, i32)> {
    let (line, style) = (vec![(x, y), (x + 24, y)], color.stroke_width(2));
    match stroke {
        Stroke::Dashed => DashedPathElement::new(line, 6, 3, style).into_dyn(),
        Stroke::Solid => PathElement::new(line, style).into_dyn(),
        Stroke::Dots => Circle::new((x + 12, y), 4, color.filled()).into_dyn(),
    }
}

/// Box plots at x = 0, 1, …: the box from the lower to the upper quartile, a bar at the
/// median, whiskers to the smallest and largest value.
fn draw_boxes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    y_label: &str,
    boxes: &[(String, Option<Quartiles>)],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let yr = range(boxes.iter().flat_map(|b| b.1.iter().flatten().copied()));
    let n = boxes.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, yr.0..yr.1)?;
    let name = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            boxes
                .get(i as usize)
                .map(|b| b.0.clone())
                .unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .x_labels(n + 1)
        .x_label_formatter(&name)
        .disable_x_mesh()
        .y_desc(y_label)
        .axis_desc_style(font(16))
        .label_style(font(13))
        .light_line_style(BLACK.mix(0.05))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    for (i, (_, quartiles)) in boxes.iter().enumerate() {
        let Some([min, q1, median, q3, max]) = *quartiles else {
            continue;
        };
        let (x, w) = (i as f64, 0.3);
        let color = PALETTE[i % PALETTE.len()];
        let line = color.stroke_width(2);
        chart.draw_series([
            Rectangle::new([(x - w, q1), (x + w, q3)], color.mix(0.25).filled()),
            Rectangle::new([(x - w, q1), (x + w, q3)], line),
        ])?;
        chart.draw_series([
            PathElement::new(
                vec![(x - w, median), (x + w, median)],
                BLACK.stroke_width(3),
            ),
            PathElement::new(vec![(x, min), (x, q1)], line),
            PathElement::new(vec![(x, q3), (x, max)], line),
            PathElement::new(vec![(x - w / 2.0, min), (x + w / 2.0, min)], line),
            PathElement::new(vec![(x - w / 2.0, max), (x + w / 2.0, max)], line),
        ])?;
    }
    Ok(())
}

/// Fig 3's 3D view. plotters' 3D frame (X, Y, Z) is right-handed with Y up, so world
/// (x, y, z) is drawn as (y, z, x): a cyclic permutation, which keeps the handedness (the
/// obvious (x, z, y) would show the trajectory mirrored).
fn draw_3d<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    paths: &[Curve<[f64; 3]>],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let all = |k: usize| {
        paths
            .iter()
            .flat_map(move |c| c.points.iter().map(move |q| q[k]))
    };
    let (mut xr, mut yr, zr) = (range(all(0)), range(all(1)), range(all(2)));
    equalize(&mut xr, &mut yr);
    let mut chart = ChartBuilder::on(area)
        .caption("3D view", font(18))
        .margin(20)
        .build_cartesian_3d(yr.0..yr.1, zr.0..zr.1, xr.0..xr.1)?;
    chart.with_projection(|mut pb| {
        pb.yaw = 0.6;
        pb.pitch = 0.35;
        pb.scale = 0.85;
        pb.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(font(13))
        .light_grid_style(BLACK.mix(0.08))
        .bold_grid_style(BLACK.mix(0.15))
        .max_light_lines(4)
        .draw()?;
    for c in paths {
        let (pts, style) = (
            c.points.iter().map(|q| (q[1], q[2], q[0])),
            c.color.stroke_width(2),
        );
        let drawn = if c.stroke == Stroke::Dashed {
            chart.draw_series(DashedLineSeries::new(pts, 8, 5, style))?
        } else {
            chart.draw_series(LineSeries::new(pts, style))?
        };
        let (color, stroke) = (c.color, c.stroke);
        drawn
            .label(&c.name)
            .legend(move |(x, y)| legend_path(x, y, color, stroke));
    }
    // plotters draws no axis titles in 3D: put them beside the edges that carry the ticks
    // (with this projection: y ticks along x = max, x ticks along y = max, z up the edge
    // x = max, y = min).
    let out = |r: (f64, f64)| r.1 + 0.2 * (r.1 - r.0);
    let mid = |r: (f64, f64)| 0.5 * (r.0 + r.1);
    let axis_titles = [
        ("y [m]", (mid(yr), zr.0, out(xr))),
        ("x [m]", (out(yr), zr.0, mid(xr))),
        ("z [m]", (yr.0, zr.1 + 0.04 * (zr.1 - zr.0), xr.1)),
    ];
    chart.draw_series(axis_titles.map(|(text, at)| Text::new(text, at, font(16))))?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(font(14))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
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
