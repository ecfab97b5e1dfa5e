//! The figures of a run, as PNG and SVG: the s-PDF (paper Fig. 2), the r/H PDF per depth and case
//! (Fig. 5), drift quantiles against depth per case with the clearance line and the paper's values,
//! and the drift against the surface inclination per depth.
//!
//! Text is drawn with the vendored DejaVu Sans registered through plotters' `ab_glyph` backend, so
//! no system font is needed. Figures are drawn into memory (an RGB buffer encoded by `png`, an SVG
//! string) and written through [`crate::sinks::atomic`]; the same inputs give the same bytes.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use rayon::prelude::*;

use crate::config::Pipeline;
use crate::sinks::figure_io::{write_png_svg, Drawing, PngEncoding};
use crate::sinks::SinkError;
use crate::slope::SlopePdf;
use crate::stats;
use crate::summary::{CaseSummary, Summary};

use super::paper::{self, Quantile};
use super::{fmt_num, CaseDrifts, FIGURES_DIR};

/// DejaVu Sans (license in `data/fonts/DejaVuSans-LICENSE.txt`).
static FONT_TTF: &[u8] = include_bytes!("../../data/fonts/DejaVuSans.ttf");
const FONT: &str = "sans-serif";

/// Peakedness values of the paper's Fig. 2.
pub const SPDF_PEAKEDNESS: [f64; 4] = [2.0, 4.0, 10.0, 100.0];

const QUANTILE_COLORS: [RGBColor; 3] = [
    RGBColor(31, 119, 180), // q0.05
    RGBColor(20, 20, 20),   // q0.5
    RGBColor(214, 39, 40),  // q0.95
];
const LINE_COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
];
const PAPER_COLOR: RGBColor = RGBColor(214, 39, 40);
const PDF_COLOR: RGBColor = RGBColor(31, 119, 180);

fn ensure_font() -> Result<(), SinkError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_TTF).is_ok());
    if ok {
        Ok(())
    } else {
        Err(SinkError::format(
            "figures",
            "the vendored font DejaVuSans.ttf did not load",
        ))
    }
}

/// File-name stems of the cases: the name reduced to `[A-Za-z0-9_-]`, made unique.
fn case_slugs(summary: &Summary) -> Vec<String> {
    unique_stems(summary.cases.iter().map(|c| c.name.as_str()))
}

/// Each name reduced to `[A-Za-z0-9_-]`, unique ignoring letter case (so no two stems name one
/// file on a case-insensitive file system): a clash gets the name's position appended.
fn unique_stems<'a>(names: impl Iterator<Item = &'a str>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for (i, name) in names.enumerate() {
        let mut s: String = name
            .chars()
            .map(|ch| {
                if ch.is_ascii_alphanumeric() || ch == '-' || ch == '_' {
                    ch
                } else {
                    '_'
                }
            })
            .collect();
        while s.is_empty() || out.iter().any(|o| o.eq_ignore_ascii_case(&s)) {
            s = format!("{s}{}", i + 1);
        }
        out.push(s);
    }
    out
}

#[cfg(test)]
mod stem_tests {
    #[test]
    fn stems_stay_unique_ignoring_letter_case() {
        let stems = super::unique_stems(["a.b", "A_b", "a_b2", "case1"].into_iter());
        assert_eq!(stems, ["a_b", "A_b2", "a_b23", "case1"]);
    }
}

/// One figure of a run; `case` indexes the summary's cases.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FigureKind {
    /// The s-PDF for several n (paper Fig. 2).
    SlopePdf,
    /// A case's r/H PDF, a panel per depth (Fig. 5); needs the members' drifts.
    DriftPdf { case: usize },
    /// A case's quantiles against depth.
    Quantiles { case: usize },
    /// A case's drift against the surface inclination; needs the members' drifts.
    DriftVsSlope { case: usize },
}

/// The figures a run draws, in writing order: the one place that decides which (the report's
/// list and the drawing both follow it). The r-PDF and r-vs-slope figures are planned only for
/// the cases in `cases`, and no per-case figure when `outputs.case_figures` is off.
fn figure_plan(pipeline: &Pipeline, summary: &Summary, cases: &[CaseDrifts]) -> Vec<FigureKind> {
    let mut plan = vec![FigureKind::SlopePdf];
    if !pipeline.outputs.case_figures {
        return plan;
    }
    for case in 0..summary.cases.len() {
        let has_drifts = cases.iter().any(|d| d.case_index == case);
        if has_drifts {
            plan.push(FigureKind::DriftPdf { case });
        }
        plan.push(FigureKind::Quantiles { case });
        if has_drifts {
            plan.push(FigureKind::DriftVsSlope { case });
        }
    }
    plan
}

impl FigureKind {
    /// File-name stem (PNG and SVG) given the cases' slugs.
    fn stem(self, slugs: &[String]) -> String {
        match self {
            FigureKind::SlopePdf => "s-pdf".to_string(),
            FigureKind::DriftPdf { case } => format!("r-pdf-{}", slugs[case]),
            FigureKind::Quantiles { case } => format!("quantiles-{}", slugs[case]),
            FigureKind::DriftVsSlope { case } => format!("r-vs-slope-{}", slugs[case]),
        }
    }

    fn caption(self, summary: &Summary) -> String {
        match self {
            FigureKind::SlopePdf => "s-PDF for n = 2, 4, 10, 100 (paper Fig. 2)".to_string(),
            FigureKind::DriftPdf { case } => format!(
                "{}: PDF of r/H, a panel per depth (paper Fig. 5)",
                summary.cases[case].name
            ),
            FigureKind::Quantiles { case } => format!(
                "{}: q0.05, q0.5, q0.95 against depth with the clearance line",
                summary.cases[case].name
            ),
            FigureKind::DriftVsSlope { case } => format!(
                "{}: drift against surface inclination, a panel per depth",
                summary.cases[case].name
            ),
        }
    }
}

/// The figures a run writes (PNG names relative to the output directory, with captions), in
/// writing order; each has an SVG of the same stem.
pub fn figure_list(
    pipeline: &Pipeline,
    summary: &Summary,
    cases: &[CaseDrifts],
) -> Vec<(String, String)> {
    let slugs = case_slugs(summary);
    figure_plan(pipeline, summary, cases)
        .into_iter()
        .map(|k| {
            (
                format!("{FIGURES_DIR}/{}.png", k.stem(&slugs)),
                k.caption(summary),
            )
        })
        .collect()
}

/// Draw every figure; returns the files written (relative to `root`).
pub fn write_figures(
    root: &Path,
    pipeline: &Pipeline,
    summary: &Summary,
    cases: &[CaseDrifts],
) -> Result<Vec<String>, SinkError> {
    ensure_font()?;
    let slugs = case_slugs(summary);
    let drifts_of = |case: usize| {
        cases
            .iter()
            .find(|d| d.case_index == case)
            .expect("the plan has drift figures only for cases with drifts")
    };
    // Figures in parallel (a sweep has hundreds; PNG deflate dominates), files listed in plan order.
    let per_figure: Vec<Result<Vec<String>, SinkError>> = figure_plan(pipeline, summary, cases)
        .par_iter()
        .map(|&kind| {
            let stem = kind.stem(&slugs);
            match kind {
                FigureKind::SlopePdf => write_figure(root, &stem, &spdf_figure()?),
                FigureKind::DriftPdf { case } => {
                    let fig = rpdf_figure(pipeline, &summary.cases[case], drifts_of(case))?;
                    write_figure(root, &stem, &fig)
                }
                FigureKind::Quantiles { case } => {
                    let c = &summary.cases[case];
                    write_figure(root, &stem, &quantile_figure(c, summary.clearance_radius_m))
                }
                FigureKind::DriftVsSlope { case } => {
                    let fig = slope_figure(pipeline, &summary.cases[case], drifts_of(case));
                    write_figure(root, &stem, &fig)
                }
            }
        })
        .collect();
    let mut files = Vec::new();
    for figure_files in per_figure {
        files.extend(figure_files?);
    }
    Ok(files)
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn write_figure<F: Drawing>(root: &Path, stem: &str, fig: &F) -> Result<Vec<String>, SinkError> {
    write_png_svg(root, FIGURES_DIR, stem, fig, PngEncoding::Compact)
}

/// Grid of panels for `n` items: up to three columns.
fn grid(n: usize) -> (usize, usize) {
    let cols = n.clamp(1, 3);
    (n.div_ceil(cols).max(1), cols)
}

fn panel_size(n: usize) -> (u32, u32) {
    let (rows, cols) = grid(n);
    (cols as u32 * 520, rows as u32 * 400 + 50)
}

/// A range that plotters can draw even for degenerate data.
fn padded(lo: f64, hi: f64) -> (f64, f64) {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        let d = if lo.abs() > 0.0 { lo.abs() * 0.1 } else { 1.0 };
        (lo - d, hi + d)
    } else {
        (lo, hi + 0.05 * (hi - lo))
    }
}

fn legend<'a, DB: DrawingBackend + 'a, X: Ranged, Y: Ranged>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    pos: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(pos)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font((FONT, 14))
        .draw()
        .map_err(err)
}

// ---------------------------------------------------------------- s-PDF (Fig. 2)

struct SpdfFigure {
    curves: Vec<(f64, Vec<(f64, f64)>)>,
}

fn spdf_figure() -> Result<SpdfFigure, SinkError> {
    let mut curves = Vec::new();
    for n in SPDF_PEAKEDNESS {
        let pdf = SlopePdf::new(n).map_err(|e| SinkError::format("figures", e))?;
        let pts = (0..=500).map(|i| {
            let s = 5.0 * i as f64 / 500.0;
            (s, pdf.pdf(s))
        });
        curves.push((n, pts.collect()));
    }
    Ok(SpdfFigure { curves })
}

impl Drawing for SpdfFigure {
    fn size(&self) -> (u32, u32) {
        (900, 600)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let ymax = self
            .curves
            .iter()
            .flat_map(|c| c.1.iter().map(|p| p.1))
            .fold(0.0, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(
                "PDF of the scaled surface slope s (paper eq. 4, Fig. 2)",
                (FONT, 24),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..5.0, 0.0..ymax)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("scaled slope s = tan μ / σ (dimensionless)")
            .y_desc("p(s) (per unit s)")
            .label_style((FONT, 15))
            .x_label_formatter(&|v| fmt_num(*v))
            .y_label_formatter(&|v| fmt_num(*v))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(err)?;
        for (i, (n, pts)) in self.curves.iter().enumerate() {
            let color = LINE_COLORS[i % LINE_COLORS.len()];
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(3)))
                .map_err(err)?
                .label(format!("n = {}", fmt_num(*n)))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
                });
        }
        legend(&mut chart, SeriesLabelPosition::UpperRight)
    }
}

// ---------------------------------------------------------------- r/H PDF (Fig. 5)

struct RPdfPanel {
    caption: String,
    /// Step outline (x = r/H, y = density per unit r/H).
    steps: Vec<(f64, f64)>,
    ours_q: [Option<f64>; 3],
    paper_q: Option<[f64; 3]>,
    x: (f64, f64),
    ymax: f64,
}

struct RPdfFigure {
    title: String,
    histogram: bool,
    panels: Vec<RPdfPanel>,
}

fn step_outline(edges: &[f64], dens: &[f64]) -> Vec<(f64, f64)> {
    let mut v = Vec::with_capacity(2 * dens.len() + 2);
    if let Some(&e0) = edges.first() {
        v.push((e0, 0.0));
    }
    for (j, &p) in dens.iter().enumerate() {
        v.push((edges[j], p));
        v.push((edges[j + 1], p));
    }
    if let Some(&e) = edges.last() {
        v.push((e, 0.0));
    }
    v
}

fn rpdf_figure(
    pipeline: &Pipeline,
    c: &CaseSummary,
    d: &CaseDrifts,
) -> Result<RPdfFigure, SinkError> {
    let paper_case = paper::matching_case(c.impact_speed_mps, c.peakedness_n, c.slope_sigma);
    let mut panels = Vec::new();
    for (di, &h) in pipeline.depths_m().iter().enumerate() {
        let drift = &d.drift_by_depth[di];
        let ds = c.depths.get(di);
        let mut caption = format!("H = {} m", fmt_num(h));
        let (edges, dens): (Vec<f64>, Vec<f64>) = match &d.ensemble.interval_probabilities {
            Some(p) => {
                let pdf = stats::quadrature_rpdf(drift, p, &pipeline.statistics)
                    .map_err(|e| SinkError::format("figures", e))?;
                if !pdf.point_masses.is_empty() {
                    let mass: f64 = pdf.point_masses.iter().map(|m| m.1).sum();
                    caption.push_str(&format!(" (+ point masses {})", fmt_num(mass)));
                }
                (
                    pdf.breakpoints_m.iter().map(|r| r / h).collect(),
                    pdf.density_per_m.iter().map(|p| p * h).collect(),
                )
            }
            None => histogram(
                &drift
                    .iter()
                    .filter_map(|r| r.map(|r| r / h))
                    .collect::<Vec<_>>(),
            ),
        };
        let ours_q = match ds {
            Some(s) => [s.q05_m, s.q50_m, s.q95_m].map(|q| q.map(|q| q / h)),
            None => [None; 3],
        };
        let paper_q = paper_case
            .and_then(|pc| paper::cell(pc, h))
            .filter(|cell| !cell.inconsistent)
            .map(|cell| [cell.q05_m / h, cell.q50_m / h, cell.q95_m / h]);
        let mut hi = edges.last().copied().unwrap_or(0.0);
        if let Some(p) = paper_q {
            hi = hi.max(p[2]);
        }
        let lo = edges.first().copied().unwrap_or(0.0).min(0.0);
        let ymax = dens.iter().copied().fold(0.0, f64::max);
        panels.push(RPdfPanel {
            caption,
            steps: step_outline(&edges, &dens),
            ours_q,
            paper_q,
            x: padded(lo, hi),
            ymax: if ymax > 0.0 { ymax * 1.1 } else { 1.0 },
        });
    }
    Ok(RPdfFigure {
        title: format!(
            "{}: PDF of r/H (V = {} m/s, n = {}, σ = {})",
            c.name,
            fmt_num(c.impact_speed_mps),
            fmt_num(c.peakedness_n),
            fmt_num(c.slope_sigma)
        ),
        histogram: d.ensemble.interval_probabilities.is_none(),
        panels,
    })
}

/// Density histogram of samples (Monte Carlo ensembles): ⌈√N⌉ equal bins, 5 to 30.
fn histogram(x: &[f64]) -> (Vec<f64>, Vec<f64>) {
    if x.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let lo = x.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let bins = ((x.len() as f64).sqrt().ceil() as usize).clamp(5, 30);
    let width = if hi > lo {
        (hi - lo) / bins as f64
    } else {
        lo.abs().max(1e-6) * 0.01
    };
    let mut counts = vec![0usize; bins];
    for &v in x {
        let k = (((v - lo) / width) as usize).min(bins - 1);
        counts[k] += 1;
    }
    let edges = (0..=bins).map(|k| lo + width * k as f64).collect();
    let n = x.len() as f64;
    let dens = counts.iter().map(|&c| c as f64 / (n * width)).collect();
    (edges, dens)
}

impl Drawing for RPdfFigure {
    fn size(&self) -> (u32, u32) {
        panel_size(self.panels.len())
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let body = root.titled(&self.title, (FONT, 26)).map_err(err)?;
        let areas = body.split_evenly(grid(self.panels.len()));
        for (p, area) in self.panels.iter().zip(areas.iter()) {
            let mut chart = ChartBuilder::on(area)
                .caption(&p.caption, (FONT, 19))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(65)
                .build_cartesian_2d(p.x.0..p.x.1, 0.0..p.ymax)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("r/H (drift / depth)")
                .y_desc("PDF (per unit r/H)")
                .x_labels(6)
                .y_labels(6)
                .label_style((FONT, 13))
                .x_label_formatter(&|v| fmt_num(*v))
                .y_label_formatter(&|v| fmt_num(*v))
                .axis_desc_style((FONT, 15))
                .draw()
                .map_err(err)?;
            let label = if self.histogram {
                "ours (histogram)"
            } else {
                "ours (eqs 16-17)"
            };
            chart
                .draw_series(
                    AreaSeries::new(p.steps.iter().copied(), 0.0, PDF_COLOR.mix(0.25))
                        .border_style(PDF_COLOR.stroke_width(2)),
                )
                .map_err(err)?
                .label(label)
                .legend(|(x, y)| {
                    Rectangle::new([(x, y - 6), (x + 18, y + 6)], PDF_COLOR.mix(0.4).filled())
                });
            let ours: Vec<f64> = p.ours_q.iter().flatten().copied().collect();
            let ymax = p.ymax;
            for (i, q) in ours.iter().enumerate() {
                let s = chart
                    .draw_series(LineSeries::new(
                        vec![(*q, 0.0), (*q, ymax)],
                        BLACK.stroke_width(2),
                    ))
                    .map_err(err)?;
                if i == 0 {
                    s.label("ours q0.05, q0.5, q0.95").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(2))
                    });
                }
            }
            if let Some(pq) = p.paper_q {
                for (i, q) in pq.iter().enumerate() {
                    let s = chart
                        .draw_series(DashedLineSeries::new(
                            vec![(*q, 0.0), (*q, ymax)],
                            8,
                            5,
                            PAPER_COLOR.stroke_width(2),
                        ))
                        .map_err(err)?;
                    if i == 0 {
                        s.label("paper q0.05, q0.5, q0.95").legend(|(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], PAPER_COLOR.stroke_width(2))
                        });
                    }
                }
            }
            // Keep the legend off the mass of the PDF.
            let mid = 0.5 * (p.x.0 + p.x.1);
            let pos = match p.ours_q[1] {
                Some(m) if m < mid => SeriesLabelPosition::UpperRight,
                _ => SeriesLabelPosition::UpperLeft,
            };
            legend(&mut chart, pos)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------- quantiles against depth

struct QuantileFigure {
    title: String,
    ours: [Vec<(f64, f64)>; 3],
    paper: [Vec<(f64, f64)>; 3],
    clearance_m: f64,
    x_max: f64,
    y: (f64, f64),
    dropped: usize,
}

fn quantile_figure(c: &CaseSummary, clearance_m: f64) -> QuantileFigure {
    let paper_case = paper::matching_case(c.impact_speed_mps, c.peakedness_n, c.slope_sigma);
    let mut ours: [Vec<(f64, f64)>; 3] = Default::default();
    let mut pap: [Vec<(f64, f64)>; 3] = Default::default();
    let mut dropped = 0;
    for d in &c.depths {
        for (k, q) in [d.q05_m, d.q50_m, d.q95_m].into_iter().enumerate() {
            match q {
                Some(v) if v > 0.0 => ours[k].push((d.depth_m, v)),
                Some(_) => dropped += 1,
                None => {}
            }
        }
        if let Some(cell) = paper_case.and_then(|pc| paper::cell(pc, d.depth_m)) {
            if !cell.inconsistent {
                for (k, q) in [Quantile::Q05, Quantile::Q50, Quantile::Q95]
                    .into_iter()
                    .enumerate()
                {
                    pap[k].push((d.depth_m, cell.value(q)));
                }
            }
        }
    }
    let all = ours
        .iter()
        .chain(pap.iter())
        .flatten()
        .map(|p| p.1)
        .chain([clearance_m]);
    let (lo, hi) = all
        .filter(|v| *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let (lo, hi) = if lo.is_finite() {
        (lo / 1.6, hi * 1.6)
    } else {
        (0.01, 100.0)
    };
    let x_max = c.depths.iter().map(|d| d.depth_m).fold(0.0, f64::max) * 1.08;
    QuantileFigure {
        title: format!(
            "{}: drift quantiles against depth (V = {} m/s, n = {}, σ = {})",
            c.name,
            fmt_num(c.impact_speed_mps),
            fmt_num(c.peakedness_n),
            fmt_num(c.slope_sigma)
        ),
        ours,
        paper: pap,
        clearance_m,
        x_max: if x_max > 0.0 { x_max } else { 1.0 },
        y: (lo, hi),
        dropped,
    }
}

impl Drawing for QuantileFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 650)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let mut chart = ChartBuilder::on(root)
            .caption(&self.title, (FONT, 22))
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..self.x_max, (self.y.0..self.y.1).log_scale())
            .map_err(err)?;
        let ydesc = if self.dropped > 0 {
            format!(
                "drift r (m, log scale; {} zero value(s) not shown)",
                self.dropped
            )
        } else {
            "drift r (m, log scale)".to_string()
        };
        chart
            .configure_mesh()
            .x_desc("depth H (m)")
            .y_desc(ydesc)
            .label_style((FONT, 15))
            .x_label_formatter(&|v| fmt_num(*v))
            .y_label_formatter(&|v| fmt_num(*v))
            .axis_desc_style((FONT, 17))
            .draw()
            .map_err(err)?;
        let x_max = self.x_max;
        let r = self.clearance_m;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, r), (x_max, r)],
                10,
                6,
                RGBColor(90, 90, 90).stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("clearance r = {} m", fmt_num(r)))
            .legend(|(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 20, y)],
                    RGBColor(90, 90, 90).stroke_width(2),
                )
            });
        for (k, label) in ["q0.05", "q0.5", "q0.95"].into_iter().enumerate() {
            let color = QUANTILE_COLORS[k];
            chart
                .draw_series(LineSeries::new(
                    self.ours[k].iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(err)?
                .label(format!("ours {label}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart
                .draw_series(
                    self.ours[k]
                        .iter()
                        .map(|&p| Circle::new(p, 4, color.filled())),
                )
                .map_err(err)?;
            if !self.paper[k].is_empty() {
                chart
                    .draw_series(
                        self.paper[k]
                            .iter()
                            .map(|&p| TriangleMarker::new(p, 7, color.stroke_width(2))),
                    )
                    .map_err(err)?
                    .label(format!("paper {label}"))
                    .legend(move |(x, y)| {
                        TriangleMarker::new((x + 10, y), 6, color.stroke_width(2))
                    });
            }
        }
        legend(&mut chart, SeriesLabelPosition::LowerRight)
    }
}

// ---------------------------------------------------------------- r against slope

struct SlopePanel {
    caption: String,
    points: Vec<(f64, f64)>,
}

struct SlopeFigure {
    title: String,
    /// Quadrature members lie on a grid: join them; Monte Carlo draws are a scatter.
    connect: bool,
    panels: Vec<SlopePanel>,
}

fn slope_figure(pipeline: &Pipeline, c: &CaseSummary, d: &CaseDrifts) -> SlopeFigure {
    let sigma = c.slope_sigma;
    let mut order: Vec<usize> = (0..d.slope_scaled.len()).collect();
    order.sort_by(|&a, &b| {
        d.slope_scaled[a]
            .total_cmp(&d.slope_scaled[b])
            .then(a.cmp(&b))
    });
    let panels = pipeline
        .depths_m()
        .iter()
        .enumerate()
        .map(|(di, &h)| {
            let row = &d.drift_by_depth[di];
            let points: Vec<(f64, f64)> = order
                .iter()
                .filter_map(|&m| {
                    row[m].map(|r| ((sigma * d.slope_scaled[m]).atan().to_degrees(), r))
                })
                .collect();
            let missing = row.iter().filter(|r| r.is_none()).count();
            let mut caption = format!("H = {} m", fmt_num(h));
            if missing > 0 {
                caption.push_str(&format!(" ({missing} member(s) did not reach it)"));
            }
            SlopePanel { caption, points }
        })
        .collect();
    SlopeFigure {
        title: format!(
            "{}: drift against surface inclination μ = atan(σ s) (σ = {})",
            c.name,
            fmt_num(sigma)
        ),
        connect: d.ensemble.interval_probabilities.is_some(),
        panels,
    }
}

impl Drawing for SlopeFigure {
    fn size(&self) -> (u32, u32) {
        panel_size(self.panels.len())
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let body = root.titled(&self.title, (FONT, 24)).map_err(err)?;
        let areas = body.split_evenly(grid(self.panels.len()));
        for (p, area) in self.panels.iter().zip(areas.iter()) {
            let xmax = p.points.iter().map(|q| q.0).fold(0.0, f64::max);
            let ymax = p.points.iter().map(|q| q.1).fold(0.0, f64::max);
            let x = padded(0.0, xmax);
            let y = padded(0.0, ymax);
            let mut chart = ChartBuilder::on(area)
                .caption(&p.caption, (FONT, 19))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(65)
                .build_cartesian_2d(x.0.max(0.0)..x.1, y.0.max(0.0)..y.1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc("surface inclination μ (deg)")
                .y_desc("drift r (m)")
                .x_labels(6)
                .y_labels(6)
                .label_style((FONT, 13))
                .x_label_formatter(&|v| fmt_num(*v))
                .y_label_formatter(&|v| fmt_num(*v))
                .axis_desc_style((FONT, 15))
                .draw()
                .map_err(err)?;
            if self.connect {
                chart
                    .draw_series(LineSeries::new(
                        p.points.iter().copied(),
                        PDF_COLOR.stroke_width(1),
                    ))
                    .map_err(err)?;
            }
            chart
                .draw_series(
                    p.points
                        .iter()
                        .map(|&q| Circle::new(q, 3, PDF_COLOR.filled())),
                )
                .map_err(err)?;
        }
        Ok(())
    }
}
