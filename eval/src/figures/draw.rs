//! How a [`Figure`] is drawn with plotters: the embedded font, panels of curves, box plots,
//! the 3D trajectory, and files of both formats.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow, bail};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::{Curve, FONT, Figure, PALETTE, Panel, Quartiles, Stroke};

/// Registers the embedded font once; every plotters text style names `FONT`.
pub(super) fn register_font() -> Result<()> {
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

/// Draws `fig` as `<stem>.svg` and `<stem>.png`.
pub(super) fn save(stem: &Path, size: (u32, u32), fig: &Figure) -> Result<Vec<PathBuf>> {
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

pub(super) fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// `[lo, hi]` of finite values with a 5 % margin; never empty.
pub(super) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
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
pub(super) fn equalize(a: &mut (f64, f64), b: &mut (f64, f64)) {
    let span = (a.1 - a.0).max(b.1 - b.0);
    for r in [a, b] {
        let mid = 0.5 * (r.0 + r.1);
        *r = (mid - 0.5 * span, mid + 0.5 * span);
    }
}

impl Figure {
    pub(super) fn draw<DB: DrawingBackend>(&self, root: DrawingArea<DB, Shift>) -> Result<()>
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

pub(super) fn draw_panel<DB: DrawingBackend>(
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
pub(super) fn legend_path<DB: DrawingBackend>(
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
pub(super) fn draw_boxes<DB: DrawingBackend>(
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
pub(super) fn draw_3d<DB: DrawingBackend>(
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
