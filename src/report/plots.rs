//! PNG charts for sweep and backend-comparison reports (plotters, drawn into an RGB buffer and encoded with `png`).
//!
//! Text uses DejaVu Sans, embedded in the binary (its licence is beside the font file), so
//! plots look the same on every machine and need no system fonts.

use super::picture::Image;
use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

/// Registers the embedded font once (every chart and picture key draws with it).
pub(super) fn ensure_font() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        // Registration only fails for a malformed font, which the embedded file is not; without
        // it plots would lose their text, not fail.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const W: u32 = 900;
const H: u32 = 560;
/// Font sizes: chart title, panel caption, axis names, tick and legend labels.
const TITLE_PT: u32 = 22;
const CAPTION_PT: u32 = 16;
const LABEL_PT: u32 = 14;
/// Grid lines at the axis ticks (no finer grid: it only adds noise).
const GRID: RGBColor = RGBColor(225, 225, 225);

pub use crate::metrics::Estimate;

fn palette(i: usize) -> RGBColor {
    // Ten colours (matplotlib's tab10), so a closed-loop chart of eight rankers and greedy-sim
    // has no two lines alike.
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

fn draw_err(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("{e}")
}

/// The name a chart shows for a ranker: `model:PATH` becomes the checkpoint folder's name
/// (`model:models/sgdor-cpu` → `sgdor-cpu`), `csv:PATH` becomes `csv:` and the file stem
/// (`csv:path/to/x.csv` → `csv:x`); a training sweep's own model (`model:cell`, not a path) and
/// anything else are shown as they are. Long paths would not fit beside a bar or in a legend.
pub fn display_name(label: &str) -> String {
    if label == crate::sweep::CELL_RANKER {
        return label.to_string();
    }
    if let Some(path) = label.strip_prefix("model:") {
        if let Some(name) = Path::new(path).file_name() {
            return name.to_string_lossy().into_owned();
        }
    } else if let Some(path) = label.strip_prefix("csv:")
        && let Some(stem) = Path::new(path).file_stem()
    {
        return format!("csv:{}", stem.to_string_lossy());
    }
    label.to_string()
}

/// A number as a chart prints it beside a bar: three decimals below 10, fewer above.
fn value_text(v: f64) -> String {
    match v.abs() {
        a if a >= 100.0 => format!("{v:.0}"),
        a if a >= 10.0 => format!("{v:.1}"),
        _ => format!("{v:.3}"),
    }
}

/// An axis tick as a person writes it: `0` not `-0.0`, `0.15` not `0.15000000000000002`.
fn tick_text(v: &f64) -> String {
    let r = (v * 1e9).round() / 1e9;
    if r == 0.0 { "0".into() } else { format!("{r}") }
}

fn label_style(size: u32) -> TextStyle<'static> {
    TextStyle::from(("sans-serif", size).into_font())
}

/// Width in pixels of `text` at `size` points (0 if it cannot be measured).
fn text_width<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, text: &str, size: u32) -> u32 {
    area.estimate_text_size(text, &label_style(size)).map(|(w, _)| w).unwrap_or(0)
}

/// The range an axis spans for `values`: it always includes 0 (bars and gains start there) and
/// leaves `pad` of the span free on the high side, and on the low side where values go below 0,
/// so nothing is drawn on the frame.
fn value_range(values: impl Iterator<Item = f64>, pad: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    let mut any = false;
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
        any = true;
    }
    if !any || hi - lo < 1e-9 {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let lo = if lo < 0.0 { lo - pad * span } else { lo };
    (lo, hi + pad * span)
}

/// A white canvas of `width` × `height` RGB pixels.
fn canvas(width: u32, height: u32) -> Vec<u8> {
    vec![255u8; (width * height * 3) as usize]
}

fn save(buf: Vec<u8>, width: u32, height: u32, path: &Path) -> Result<()> {
    Image { width, height, rgb: buf }.save_png(path)
}

/// The mark of a legend entry.
enum LegendMark {
    /// A line with a dot (a series of a line chart).
    Line(RGBColor),
    /// A filled square (a bar colour).
    Swatch(RGBColor),
}

/// Draws a legend in its own column (`area`), top-aligned with the plot, so it never covers
/// data.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    top: i32,
    entries: &[(String, LegendMark)],
) -> Result<()> {
    for (i, (name, key)) in entries.iter().enumerate() {
        let y = top + 12 + 24 * i as i32;
        match key {
            LegendMark::Line(c) => {
                area.draw(&PathElement::new(vec![(8, y), (32, y)], c.stroke_width(2))).map_err(draw_err)?;
                area.draw(&Circle::new((20, y), 4, c.filled())).map_err(draw_err)?;
            }
            LegendMark::Swatch(c) => {
                area.draw(&Rectangle::new([(12, y - 7), (26, y + 7)], c.mix(0.8).filled())).map_err(draw_err)?;
            }
        }
        area.draw(&Text::new(name.clone(), (40, y), label_style(LABEL_PT).pos(Pos::new(HPos::Left, VPos::Center))))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// Width of a legend column holding `names`.
fn legend_width<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, names: &[String]) -> u32 {
    names.iter().map(|n| text_width(area, n, LABEL_PT)).max().unwrap_or(0) + 56
}

/// Horizontal bars with interval whiskers, one per estimate, top to bottom in the given order,
/// each labelled on the left (rankers by their [`display_name`]) and with its mean printed at the
/// whisker's end. `value_label` names the value axis.
pub fn bar_chart(path: &Path, title: &str, value_label: &str, bars: &[Estimate]) -> Result<()> {
    ensure_font();
    let n = bars.len().max(1);
    let height = H.max(110 + 34 * n as u32);
    let mut buf = canvas(W, height);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let names: Vec<String> = bars.iter().map(|b| display_name(&b.label)).collect();
        let name_w = names.iter().map(|l| text_width(&root, l, LABEL_PT)).max().unwrap_or(0) + 16;
        // Room right of the longest whisker for its printed mean.
        let (lo, hi) = value_range(bars.iter().flat_map(|b| [b.mean, b.lo, b.hi]), 0.14);
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", TITLE_PT))
            .margin(16)
            .margin_right(24)
            .x_label_area_size(50)
            .y_label_area_size(name_w)
            .build_cartesian_2d(lo..hi, -0.5..(n as f64 - 0.5))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .bold_line_style(GRID)
            .max_light_lines(0)
            .y_labels(0)
            .x_label_formatter(&tick_text)
            .x_desc(value_label)
            .label_style(("sans-serif", LABEL_PT))
            .axis_desc_style(("sans-serif", LABEL_PT))
            .draw()
            .map_err(draw_err)?;
        // Bar i sits at height n-1-i so that the first bar is on top; bars fill 64 % of their
        // row, the rest is the gap between them.
        let row = |i: usize| (n - 1 - i) as f64;
        let name_style = label_style(LABEL_PT).pos(Pos::new(HPos::Right, VPos::Center));
        let value_style = label_style(LABEL_PT - 1).pos(Pos::new(HPos::Left, VPos::Center));
        for (i, (b, name)) in bars.iter().zip(&names).enumerate() {
            let (y, c) = (row(i), palette(i));
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, y - 0.32), (b.mean, y + 0.32)],
                    c.mix(0.8).filled(),
                )))
                .map_err(draw_err)?;
            whisker_x(&mut chart, b.lo, b.hi, y, 0.12, BLACK.stroke_width(2))?;
            let end = if b.hi.is_finite() { b.hi.max(b.mean) } else { b.mean };
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at((end, y)) + Text::new(value_text(b.mean), (6, 0), value_style.clone()),
                ))
                .map_err(draw_err)?;
            let (px, py) = chart.backend_coord(&(lo, y));
            root.draw(&Text::new(name.clone(), (px - 8, py), name_style.clone())).map_err(draw_err)?;
        }
        if lo < 0.0 {
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(0.0, -0.5), (0.0, n as f64 - 0.5)], BLACK)))
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    save(buf, W, height, path)
}

/// A horizontal interval whisker from `lo` to `hi` at height `y`, with end caps `cap` tall.
fn whisker_x<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>,
    lo: f64,
    hi: f64,
    y: f64,
    cap: f64,
    style: ShapeStyle,
) -> Result<()> {
    if !(lo.is_finite() && hi.is_finite()) {
        return Ok(());
    }
    let lines = [vec![(lo, y), (hi, y)], vec![(lo, y - cap), (lo, y + cap)], vec![(hi, y - cap), (hi, y + cap)]];
    chart.draw_series(lines.into_iter().map(|l| PathElement::new(l, style))).map_err(draw_err)?;
    Ok(())
}

/// Groups of horizontal bars with interval whiskers: one group per entry of `groups` (top to
/// bottom, labelled by [`display_name`]), one bar per series inside each group, the series
/// named in a legend beside the plot. `series[s].1[g]` is series s's estimate for group g
/// (`None`: no bar).
pub fn grouped_bar_chart(
    path: &Path,
    title: &str,
    value_label: &str,
    groups: &[String],
    series: &[(String, Vec<Option<Estimate>>)],
) -> Result<()> {
    ensure_font();
    let (ng, ns) = (groups.len().max(1), series.len().max(1));
    let height = H.max(110 + (ng * (16 * ns + 14)) as u32);
    let mut buf = canvas(W, height);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let legend: Vec<String> = series.iter().map(|(n, _)| display_name(n)).collect();
        let (plot, side) = root.split_horizontally(W - legend_width(&root, &legend));
        let names: Vec<String> = groups.iter().map(|g| display_name(g)).collect();
        let name_w = names.iter().map(|l| text_width(&root, l, LABEL_PT)).max().unwrap_or(0) + 16;
        let (lo, hi) =
            value_range(series.iter().flat_map(|(_, v)| v.iter().flatten().flat_map(|e| [e.mean, e.lo, e.hi])), 0.06);
        let mut chart = ChartBuilder::on(&plot)
            .caption(title, ("sans-serif", TITLE_PT))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(name_w)
            .build_cartesian_2d(lo..hi, -0.5..(ng as f64 - 0.5))
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .bold_line_style(GRID)
            .max_light_lines(0)
            .y_labels(0)
            .x_label_formatter(&tick_text)
            .x_desc(value_label)
            .label_style(("sans-serif", LABEL_PT))
            .axis_desc_style(("sans-serif", LABEL_PT))
            .draw()
            .map_err(draw_err)?;
        // Group g fills 80 % of its row, split evenly among the series, first series on top.
        let band = 0.8 / ns as f64;
        let name_style = label_style(LABEL_PT).pos(Pos::new(HPos::Right, VPos::Center));
        for (g, name) in names.iter().enumerate() {
            let centre = (ng - 1 - g) as f64;
            for (s, (_, values)) in series.iter().enumerate() {
                let Some(Some(e)) = values.get(g) else { continue };
                let y = centre + 0.4 - band * (s as f64 + 0.5);
                let c = palette(s);
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(0.0, y - 0.4 * band), (e.mean, y + 0.4 * band)],
                        c.mix(0.8).filled(),
                    )))
                    .map_err(draw_err)?;
                whisker_x(&mut chart, e.lo, e.hi, y, 0.25 * band, BLACK.stroke_width(1))?;
            }
            let (px, py) = chart.backend_coord(&(lo, centre));
            root.draw(&Text::new(name.clone(), (px - 8, py), name_style.clone())).map_err(draw_err)?;
        }
        if lo < 0.0 {
            chart
                .draw_series(std::iter::once(PathElement::new(vec![(0.0, -0.5), (0.0, ng as f64 - 0.5)], BLACK)))
                .map_err(draw_err)?;
        }
        let top = chart.backend_coord(&(lo, ng as f64 - 0.5)).1;
        let entries: Vec<(String, LegendMark)> =
            legend.into_iter().enumerate().map(|(s, n)| (n, LegendMark::Swatch(palette(s)))).collect();
        draw_legend(&side, top, &entries)?;
        root.present().map_err(draw_err)?;
    }
    save(buf, W, height, path)
}

/// Lines of means with interval whiskers over categorical x positions `ticks`; one series per
/// name, each with one estimate per tick (`None` where missing). The series are named in a
/// legend beside the plot and drawn slightly apart along x so that their whiskers do not hide
/// each other; points are joined by lines only when every tick is a number (an ordered axis).
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    ticks: &[String],
    series: &[(String, Vec<Option<Estimate>>)],
) -> Result<()> {
    ensure_font();
    let mut buf = canvas(W, H);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let legend: Vec<String> = series.iter().map(|(n, _)| display_name(n)).collect();
        let (plot, side) = root.split_horizontally(W - legend_width(&root, &legend));
        let (lo, hi) =
            value_range(series.iter().flat_map(|(_, v)| v.iter().flatten().flat_map(|e| [e.mean, e.lo, e.hi])), 0.06);
        let n = ticks.len().max(1);
        let tick_names: Vec<String> = ticks.iter().map(|t| display_name(t)).collect();
        let plot_w = plot.dim_in_pixel().0.saturating_sub(110).max(1);
        let widest = tick_names.iter().map(|t| text_width(&root, t, LABEL_PT)).max().unwrap_or(0);
        // Tick names that would run into each other are written upwards instead.
        let upright = widest + 8 > plot_w / n as u32;
        let x_area = if upright { widest + 40 } else { 50 };
        let mut chart = ChartBuilder::on(&plot)
            .caption(title, ("sans-serif", TITLE_PT))
            .margin(16)
            .x_label_area_size(x_area)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), lo..hi)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .bold_line_style(GRID)
            .max_light_lines(0)
            .x_labels(0)
            .y_label_formatter(&tick_text)
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", LABEL_PT))
            .axis_desc_style(("sans-serif", LABEL_PT))
            .draw()
            .map_err(draw_err)?;
        for (i, t) in tick_names.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(i as f64, lo));
            root.draw(&PathElement::new(vec![(px, py), (px, py + 5)], BLACK)).map_err(draw_err)?;
            let text = if upright {
                Text::new(
                    t.clone(),
                    (px, py + 8),
                    label_style(LABEL_PT).transform(FontTransform::Rotate270).pos(Pos::new(HPos::Right, VPos::Center)),
                )
            } else {
                Text::new(t.clone(), (px, py + 8), label_style(LABEL_PT).pos(Pos::new(HPos::Center, VPos::Top)))
            };
            root.draw(&text).map_err(draw_err)?;
        }
        let ordered = ticks.iter().all(|t| t.trim().parse::<f64>().is_ok());
        let ns = series.len().max(1);
        let spread = 0.3f64.min(0.06 * (ns - 1) as f64);
        for (si, (_, values)) in series.iter().enumerate() {
            let c = palette(si);
            let dx = if ns > 1 { spread * (si as f64 / (ns - 1) as f64 - 0.5) } else { 0.0 };
            let pts: Vec<(f64, f64)> =
                values.iter().enumerate().filter_map(|(i, e)| e.as_ref().map(|e| (i as f64 + dx, e.mean))).collect();
            if ordered {
                chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))).map_err(draw_err)?;
            }
            for (i, e) in values.iter().enumerate() {
                if let Some(e) = e
                    && e.lo.is_finite()
                    && e.hi.is_finite()
                {
                    let x = i as f64 + dx;
                    let caps = [vec![(x, e.lo), (x, e.hi)]];
                    chart
                        .draw_series(caps.into_iter().map(|l| PathElement::new(l, c.stroke_width(1))))
                        .map_err(draw_err)?;
                    for v in [e.lo, e.hi] {
                        chart
                            .draw_series(std::iter::once(
                                EmptyElement::at((x, v)) + PathElement::new(vec![(-3, 0), (3, 0)], c.stroke_width(1)),
                            ))
                            .map_err(draw_err)?;
                    }
                }
            }
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled()))).map_err(draw_err)?;
        }
        let top = chart.backend_coord(&(0.0, hi)).1;
        let entries: Vec<(String, LegendMark)> =
            legend.into_iter().enumerate().map(|(s, n)| (n, LegendMark::Line(palette(s)))).collect();
        draw_legend(&side, top, &entries)?;
        root.present().map_err(draw_err)?;
    }
    save(buf, W, H, path)
}

/// A scatter plot of named point groups, one panel per group side by side on shared axes (the
/// groups of a sweep are the same pushes scored by different labels: drawn over each other they
/// hide each other), each panel captioned with its group's name.
pub fn scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    scatter_panels(path, title, x_label, y_label, groups, false)
}

/// A scatter of paired values (the same trial measured two ways): as [`scatter`], with both axes
/// over the same range and the diagonal y = x drawn, so that agreement reads as closeness to it.
pub fn paired_scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    scatter_panels(path, title, x_label, y_label, groups, true)
}

fn scatter_panels(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    groups: &[(String, Vec<(f64, f64)>)],
    paired: bool,
) -> Result<()> {
    ensure_font();
    let panels = groups.len().max(1);
    let width = W.max(120 + 400 * panels as u32);
    let mut buf = canvas(width, H);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, H)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let finite = || groups.iter().flat_map(|g| g.1.iter()).filter(|p| p.0.is_finite() && p.1.is_finite());
        let (mut xlo, mut xhi) = padded_range(finite().map(|p| p.0));
        let (mut ylo, mut yhi) = padded_range(finite().map(|p| p.1));
        if paired {
            (xlo, xhi) = (xlo.min(ylo), xhi.max(yhi));
            (ylo, yhi) = (xlo, xhi);
        }
        let body = root.margin(10, 0, 0, 0).titled(title, ("sans-serif", TITLE_PT)).map_err(draw_err)?;
        let areas = body.split_evenly((1, panels));
        for (gi, area) in areas.iter().enumerate() {
            let (name, pts) = groups.get(gi).map(|(n, p)| (n.as_str(), p.as_slice())).unwrap_or(("", &[]));
            let c = palette(gi);
            let mut chart = ChartBuilder::on(area)
                .caption(name, ("sans-serif", CAPTION_PT))
                .margin(12)
                .x_label_area_size(50)
                .y_label_area_size(70)
                .build_cartesian_2d(xlo..xhi, ylo..yhi)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .bold_line_style(GRID)
                .max_light_lines(0)
                .x_label_formatter(&tick_text)
                .y_label_formatter(&tick_text)
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", LABEL_PT))
                .axis_desc_style(("sans-serif", LABEL_PT))
                .draw()
                .map_err(draw_err)?;
            if paired {
                chart
                    .draw_series(std::iter::once(PathElement::new(vec![(xlo, xlo), (xhi, xhi)], BLACK.mix(0.35))))
                    .map_err(draw_err)?;
            }
            chart
                .draw_series(
                    pts.iter()
                        .filter(|p| p.0.is_finite() && p.1.is_finite())
                        .map(|&p| Circle::new(p, 3, c.mix(0.6).filled())),
                )
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    save(buf, width, H, path)
}

/// The range an axis of a scatter spans: the data's, 0 included, with 5 % of the span free on
/// both sides so that no point sits on the frame.
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (0.0f64, 0.0f64);
    for v in values {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let pad = ((hi - lo) * 0.05).max(1e-3);
    (lo - pad, hi + pad)
}

/// Draws a sweep's plots into `out`.
pub fn draw_sweep_plots(out: &Path, p: &crate::sweep::run::SweepPlots) -> Result<()> {
    for b in &p.bars {
        bar_chart(&out.join(&b.file), &b.title, &b.y_label, &b.bars)?;
    }
    for l in &p.lines {
        line_chart(&out.join(&l.file), &l.title, &l.x_label, &l.y_label, &l.ticks, &l.series)?;
    }
    for s in &p.scatters {
        scatter(&out.join(&s.file), &s.title, &s.x_label, &s.y_label, &s.groups)?;
    }
    Ok(())
}

/// Draws a backend comparison's plots into `out`: `gain1-by-model.png` (mean gain@1 per ranker
/// under each physics model, with 95 % intervals) and one `gain-A-vs-B.png` scatter of the
/// per-trial gains per pair of models (clean trials only, the diagonal marking agreement).
pub fn draw_comparison(out: &Path, c: &crate::sim::compare::Comparison) -> Result<()> {
    let Some(first) = c.runs.first() else { return Ok(()) };
    let ticks: Vec<String> = first.output.summary.iter().map(|s| s.ranker.clone()).collect();
    let series: Vec<(String, Vec<Option<Estimate>>)> = c
        .runs
        .iter()
        .map(|r| {
            let points = ticks
                .iter()
                .map(|t| {
                    r.output.summary.iter().find(|s| &s.ranker == t).and_then(|s| s.gain[0]).map(|m| Estimate {
                        label: t.clone(),
                        mean: m.mean,
                        lo: m.lo,
                        hi: m.hi,
                    })
                })
                .collect();
            (r.model.label(), points)
        })
        .collect();
    grouped_bar_chart(
        &out.join("gain1-by-model.png"),
        "gain@1 per ranker and physics model",
        "mean gain@1 (95 % CI)",
        &ticks,
        &series,
    )?;
    for p in &c.summary {
        let pts: Vec<(f64, f64)> = c
            .pairs
            .iter()
            .filter(|r| r.a == p.a && r.b == p.b && !r.failed_a && !r.failed_b)
            .map(|r| (r.gain_a, r.gain_b))
            .collect();
        let title = format!(
            "per-trial gain: {} vs {} (r = {})",
            p.a,
            p.b,
            p.gain_pearson.map(|r| format!("{r:.2}")).unwrap_or_else(|| "-".into())
        );
        paired_scatter(
            &out.join(format!("gain-{}-vs-{}.png", p.a, p.b)),
            &title,
            &format!("gain, {}", p.a),
            &format!("gain, {}", p.b),
            &[(format!("{} trials", pts.len()), pts)],
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_render_to_png() {
        let t = tempfile::tempdir().unwrap();
        let e = |l: &str, m: f64| Estimate { label: l.into(), mean: m, lo: m - 0.1, hi: m + 0.1 };
        bar_chart(&t.path().join("b.png"), "Mean gain", "gain@1", &[e("oracle", 0.6), e("random", 0.2)]).unwrap();
        line_chart(
            &t.path().join("l.png"),
            "Gain vs distance",
            "push.distance",
            "gain@1",
            &["0.03".into(), "0.06".into()],
            &[("oracle".into(), vec![Some(e("", 0.3)), Some(e("", 0.5))])],
        )
        .unwrap();
        scatter(
            &t.path().join("s.png"),
            "Label vs gain",
            "exclusive",
            "gain",
            &[("leaves".into(), vec![(0.1, 0.2), (0.5, 0.4)])],
        )
        .unwrap();
        // Names too long for their slot: tick names written upwards, rankers shortened.
        line_chart(
            &t.path().join("u.png"),
            "Long ticks",
            "variant",
            "gain@1",
            &(0..10).map(|i| format!("a-rather-long-variant-{i}")).collect::<Vec<_>>(),
            &[("model:models/sgdor-cpu".into(), (0..10).map(|i| Some(e("", 0.1 * i as f64))).collect())],
        )
        .unwrap();
        grouped_bar_chart(
            &t.path().join("g.png"),
            "Grouped",
            "gain@1",
            &["oracle".into(), "csv:dir/mine.csv".into()],
            &[
                ("rapier-chain".into(), vec![Some(e("", 0.3)), Some(e("", -0.05))]),
                ("mujoco-chain".into(), vec![Some(e("", 0.2)), None]),
            ],
        )
        .unwrap();
        paired_scatter(
            &t.path().join("p.png"),
            "Paired",
            "a",
            "b",
            &[("3 trials".into(), vec![(0.0, 0.1), (0.2, 0.25), (-0.1, 0.0)])],
        )
        .unwrap();
        for f in ["b.png", "l.png", "s.png", "u.png", "g.png", "p.png"] {
            let bytes = std::fs::read(t.path().join(f)).unwrap();
            assert_eq!(&bytes[1..4], b"PNG");
            assert!(bytes.len() > 5000, "{f} suspiciously small: {}", bytes.len());
        }
    }

    #[test]
    fn display_names_are_short() {
        assert_eq!(display_name("model:models/sgdor-cpu"), "sgdor-cpu");
        assert_eq!(display_name("model:models/sgdor-cpu/"), "sgdor-cpu");
        assert_eq!(display_name("model:cell"), "model:cell");
        assert_eq!(display_name("csv:path/to/x.csv"), "csv:x");
        assert_eq!(display_name("oracle-mass"), "oracle-mass");
        assert_eq!(display_name("random:4"), "random:4");
        assert_eq!(tick_text(&-0.0), "0");
        assert_eq!(tick_text(&(0.1 + 0.05)), "0.15");
        assert_eq!(tick_text(&1.0), "1");
    }

    #[test]
    fn ranges_hold_zero_and_leave_room() {
        assert_eq!(value_range([0.2, 0.5].into_iter(), 0.1), (0.0, 0.55));
        let (lo, hi) = value_range([-0.1, 0.3].into_iter(), 0.1);
        assert!((lo + 0.14).abs() < 1e-12 && (hi - 0.34).abs() < 1e-12, "{lo} {hi}");
        assert_eq!(value_range(std::iter::empty(), 0.1), (0.0, 1.0));
        assert_eq!(value_range([f64::NAN].into_iter(), 0.1), (0.0, 1.0));
        let (lo, hi) = padded_range([1.0, 3.0].into_iter());
        assert!((lo + 0.15).abs() < 1e-12 && (hi - 3.15).abs() < 1e-12, "{lo} {hi}");
    }
}
