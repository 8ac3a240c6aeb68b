//! PNG plots of a run, after the paper's Figs. 4–8, against sim time (s
//! from the run's first sim stamp).
//!
//! - Each figure's title names the run, the planner mode and the scenario.
//! - Phase changes reported by the planner are grey dashed vertical lines.
//! - The cycles on which the planner held ([`Hold`], from `plan/status`)
//!   are shaded bands in the panels of the planner's outputs (Figs. 4b, 7
//!   and 8), at least a few pixels wide so that a two-cycle hold shows.
//!   The planner's own values (EE error, CoG shift) have no point there:
//!   their lines break instead of dropping to 0.
//! - Legends sit in a column right of each plotting area, never over the
//!   data.
//! - Joints that the airframe locks (equal lower and upper limits, such as
//!   q1 of the paper's arm) are not plotted; the figure's title says so.
//! - Tick labels print as many decimals as the axis needs, and never "-0".
//!
//! | file | what |
//! |---|---|
//! | `fig4_ee_target.png` | EE and target x, y, z (ground truth, else the estimate); the EE error on a log scale with the scenario's grasp tolerance |
//! | `fig5_joints.png` | measured angles of the free joints, the goals written to the servos, the limits |
//! | `fig6_quadrotor.png` | body x, y, z, yaw and the integrated body-velocity reference |
//! | `fig7_references.png` | (a) free joints' rate and (b) body-velocity references with their bounds |
//! | `fig8_cog.png` | CoG shift: ground truth and the planner's value |
//!
//! Text is drawn with the DejaVu Sans font built into the binary, so no
//! system fonts are needed.

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::coord::ranged1d::ValueFormatter;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::register_font;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use uam_config::{Airframe, Joint, Scenario};
use uam_msgs::{Phase, PlannerStatus};
use uam_record::RunInfo;
use uam_record::recording::Recording;

const FONT: &str = "sans-serif";
static FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Registers the built-in font once.
fn font_ready() -> anyhow::Result<()> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok());
    if ok {
        Ok(())
    } else {
        Err(anyhow!("the built-in plot font does not load"))
    }
}

fn pe<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("plotting: {e}")
}

const BLUE_: RGBColor = RGBColor(31, 119, 180);
const RED_: RGBColor = RGBColor(214, 39, 40);
const GREEN_: RGBColor = RGBColor(44, 160, 44);
const ORANGE_: RGBColor = RGBColor(255, 127, 14);
const GREY_: RGBColor = RGBColor(140, 140, 140);
/// Shading of a [`Hold::Safety`] band.
const SAFETY_SHADE: RGBColor = RGBColor(250, 190, 190);
/// Shading of a [`Hold::NotEngaged`] band.
const ENGAGE_SHADE: RGBColor = RGBColor(215, 215, 235);

/// Width of the legend column right of each plotting area, px.
const LEGEND_W: u32 = 240;
/// Height of a figure's two title lines, px.
const TITLE_H: u32 = 70;
/// Height of one panel, px.
const PANEL_H: u32 = 260;
/// Width of one column of panels, px.
const COLUMN_W: u32 = 1000;

/// `PlannerStatus::flags` bit of the planner (`uam-planner`'s
/// `FLAG_AUTOPILOT_HOLD`): zero references because the autopilot is not
/// armed in offboard mode (or its state is stale).
pub const FLAG_AUTOPILOT_HOLD: u64 = 1 << 3;
/// `PlannerStatus::flags` bit of the planner (`uam-planner`'s
/// `FLAG_SAFETY_HOLD`): the cycle could not plan and zero references went
/// out at once.
pub const FLAG_SAFETY_HOLD: u64 = 1 << 5;

/// Why the planner held on a cycle: it published no planned reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Hold {
    /// The cycle could not plan: `published == 0` or [`FLAG_SAFETY_HOLD`]
    /// (`skip_reason` says why). Zero references, or none, went out.
    Safety,
    /// The autopilot was not engaged ([`FLAG_AUTOPILOT_HOLD`]): zero
    /// references by design, the mission not started or paused.
    NotEngaged,
}

impl Hold {
    /// How the planner held on the cycle of `s`; `None` when it planned.
    pub fn of(s: &PlannerStatus) -> Option<Hold> {
        if s.published == 0 || s.flags & FLAG_SAFETY_HOLD != 0 {
            Some(Hold::Safety)
        } else if s.flags & FLAG_AUTOPILOT_HOLD != 0 {
            Some(Hold::NotEngaged)
        } else {
            None
        }
    }

    fn label(self) -> &'static str {
        match self {
            Hold::Safety => "planner hold (no plan)",
            Hold::NotEngaged => "hold: autopilot not engaged",
        }
    }

    fn shade(self) -> RGBColor {
        match self {
            Hold::Safety => SAFETY_SHADE,
            Hold::NotEngaged => ENGAGE_SHADE,
        }
    }
}

/// A run of consecutive cycles on which the planner held: from the first
/// held status to the next status that planned (s on the plot's axis).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Band {
    t0: f64,
    t1: f64,
    kind: Hold,
}

/// What a figure's second title line says about the run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunLabel {
    /// The run: its folder's name.
    pub run: String,
    /// The planner mode (`paper`, ...).
    pub mode: String,
    /// The scenario's name.
    pub scenario: String,
}

impl RunLabel {
    /// The label of the run in folder `dir` described by `info`, playing
    /// `scenario`.
    pub fn of(dir: &Path, info: &RunInfo, scenario: &Scenario) -> Self {
        let abs = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
        let run = abs
            .components()
            .next_back()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .unwrap_or_default();
        RunLabel {
            run,
            mode: info.mode.clone(),
            scenario: scenario.name.clone(),
        }
    }

    /// The text of the line.
    pub fn text(&self) -> String {
        format!(
            "run {}  ·  mode {}  ·  scenario {}",
            self.run, self.mode, self.scenario
        )
    }
}

/// One curve of a panel; a non-finite point breaks the line there.
struct Line {
    label: String,
    pts: Vec<(f64, f64)>,
    color: RGBColor,
    dashed: bool,
}

impl Line {
    fn solid(label: &str, color: RGBColor, pts: Vec<(f64, f64)>) -> Self {
        Line {
            label: label.into(),
            pts,
            color,
            dashed: false,
        }
    }
    fn dashed(label: &str, color: RGBColor, pts: Vec<(f64, f64)>) -> Self {
        Line {
            dashed: true,
            ..Line::solid(label, color, pts)
        }
    }
}

/// The pieces of `pts` between its non-finite points (and, with `log`,
/// its points ≤ 0, which a log axis cannot show).
fn segments(pts: &[(f64, f64)], log: bool) -> Vec<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    let mut cur = Vec::new();
    for &(t, y) in pts {
        if t.is_finite() && y.is_finite() && (!log || y > 0.0) {
            cur.push((t, y));
        } else if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// One chart: a title, a y-axis label and its curves.
struct Panel {
    title: String,
    y_desc: String,
    lines: Vec<Line>,
    /// A log y axis (values ≤ 0 are left out).
    log_y: bool,
    /// Shade the planner's holds.
    holds: bool,
}

impl Panel {
    fn new(title: impl Into<String>, y_desc: impl Into<String>, lines: Vec<Line>) -> Self {
        Panel {
            title: title.into(),
            y_desc: y_desc.into(),
            lines,
            log_y: false,
            holds: false,
        }
    }
    fn with_holds(mut self) -> Self {
        self.holds = true;
        self
    }
}

/// Time axis, phase marks and planner holds shared by the panels of a run.
struct Axis {
    t0_ns: u64,
    t_end_s: f64,
    phases: Vec<(f64, &'static str)>,
    holds: Vec<Band>,
}

impl Axis {
    fn of(rec: &Recording) -> Self {
        let firsts = [
            rec.clock.first().map(|r| r.msg.header.stamp_ns),
            rec.truth.first().map(|r| r.msg.header.stamp_ns),
            rec.state.first().map(|r| r.msg.header.stamp_ns),
            rec.joint_state.first().map(|r| r.msg.header.stamp_ns),
            rec.status.first().map(|r| r.msg.header.stamp_ns),
        ];
        let t0_ns = firsts.iter().flatten().copied().min().unwrap_or(0);
        let mut ax = Axis {
            t0_ns,
            t_end_s: 0.0,
            phases: Vec::new(),
            holds: Vec::new(),
        };
        let lasts = [
            rec.clock.last().map(|r| r.msg.header.stamp_ns),
            rec.truth.last().map(|r| r.msg.header.stamp_ns),
            rec.state.last().map(|r| r.msg.header.stamp_ns),
            rec.joint_state.last().map(|r| r.msg.header.stamp_ns),
            rec.status.last().map(|r| r.msg.header.stamp_ns),
        ];
        ax.t_end_s = lasts.iter().flatten().map(|s| ax.t(*s)).fold(1.0, f64::max);
        let mut prev = None;
        for r in &rec.status {
            let p = Phase::from_u64(r.msg.phase);
            if prev.is_some_and(|q| q != p) {
                ax.phases.push((ax.t(r.msg.header.stamp_ns), p.name()));
            }
            prev = Some(p);
        }
        ax.holds = hold_bands(rec, &ax);
        ax
    }

    /// Seconds from the first stamp.
    fn t(&self, stamp_ns: u64) -> f64 {
        (stamp_ns as i128 - self.t0_ns as i128) as f64 * 1e-9
    }

    /// The bands of `kind`.
    fn holds_of(&self, kind: Hold) -> impl Iterator<Item = &Band> {
        self.holds.iter().filter(move |b| b.kind == kind)
    }
}

/// The planner's holds: runs of consecutive statuses that held the same
/// way, each from its first status to the next status (the last one
/// lasts one cycle).
fn hold_bands(rec: &Recording, ax: &Axis) -> Vec<Band> {
    let mut out: Vec<Band> = Vec::new();
    let mut open: Option<Band> = None;
    let mut prev_t = None;
    for r in &rec.status {
        let t = ax.t(r.msg.header.stamp_ns);
        let kind = Hold::of(&r.msg);
        if let Some(b) = open.as_mut() {
            if Some(b.kind) == kind {
                b.t1 = t;
                prev_t = Some(t);
                continue;
            }
            b.t1 = t;
            out.push(*b);
            open = None;
        }
        if let Some(kind) = kind {
            open = Some(Band { t0: t, t1: t, kind });
        }
        prev_t = Some(t);
    }
    if let Some(mut b) = open {
        // The last held cycle: one median-ish cycle long.
        let cycle = rec.status.windows(2).last().map_or(0.0, |w| {
            ax.t(w[1].msg.header.stamp_ns) - ax.t(w[0].msg.header.stamp_ns)
        });
        b.t1 = prev_t.unwrap_or(b.t0) + cycle.max(0.0);
        out.push(b);
    }
    out
}

/// The y range of a panel's curves, padded; a flat curve gets a small span.
fn y_range(lines: &[Line]) -> (f64, f64) {
    let ys = lines
        .iter()
        .flat_map(|l| l.pts.iter().map(|p| p.1))
        .filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
        (lo.min(y), hi.max(y))
    });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = hi - lo;
    if span < 1e-9 {
        let d = (0.1 * lo.abs()).max(0.01);
        return (lo - d, hi + d);
    }
    (lo - 0.08 * span, hi + 0.08 * span)
}

/// The y range of a log panel: its positive values (from 0.1 mm), padded.
fn log_range(lines: &[Line]) -> (f64, f64) {
    let ys = lines
        .iter()
        .flat_map(|l| l.pts.iter().map(|p| p.1))
        .filter(|y| y.is_finite() && *y > 0.0);
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
        (lo.min(y), hi.max(y))
    });
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    let lo = lo.max(1e-4);
    let hi = hi.max(lo * 10.0);
    (lo / 1.5, hi * 1.5)
}

/// Drops trailing zeros of a decimal number, and the sign of a zero.
fn trim_number(s: String) -> String {
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".to_string() } else { s }
}

/// A tick label of `v` on a linear axis spanning `span`: enough decimals
/// for its ticks (about ten over the span), no trailing zeros, and a
/// negative zero (or a value that rounds to zero) printed as `0`.
pub fn fmt_tick(v: f64, span: f64) -> String {
    let step = (span.abs() / 10.0).max(1e-12);
    let decimals = (1 - step.log10().floor() as i32).clamp(0, 9) as usize;
    trim_number(format!("{v:.decimals$}"))
}

/// A tick label of `v` on a log axis: one more significant digit than
/// its decade needs, no trailing zeros.
pub fn fmt_log(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return trim_number(format!("{v}"));
    }
    let decimals = (1 - v.log10().floor() as i32).clamp(0, 9) as usize;
    trim_number(format!("{v:.decimals$}"))
}

/// Draws one panel into `area`: the chart, and its legend in a column on
/// the right; `label_phases` writes the phase names.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
    ax: &Axis,
    label_phases: bool,
) -> anyhow::Result<()> {
    let (w, _) = area.dim_in_pixel();
    let (plot, legend) = area.split_horizontally(w.saturating_sub(LEGEND_W));
    let mut builder = ChartBuilder::on(&plot);
    builder
        .caption(&panel.title, (FONT, 18))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(62);
    if panel.log_y {
        let (y0, y1) = log_range(&panel.lines);
        let chart = builder
            .build_cartesian_2d(0.0..ax.t_end_s, (y0..y1).log_scale())
            .map_err(pe)?;
        let at = move |f: f64| y0 * (y1 / y0).powf(f);
        draw_chart(chart, panel, ax, label_phases, (y0, y1), at, &|v| {
            fmt_log(*v)
        })?;
    } else {
        let (y0, y1) = y_range(&panel.lines);
        let chart = builder
            .build_cartesian_2d(0.0..ax.t_end_s, y0..y1)
            .map_err(pe)?;
        let at = move |f: f64| y0 + f * (y1 - y0);
        draw_chart(chart, panel, ax, label_phases, (y0, y1), at, &|v| {
            fmt_tick(*v, y1 - y0)
        })?;
    }
    draw_legend(&legend, panel, ax)
}

/// The hold kinds shaded in `panel`.
fn shaded(panel: &Panel, ax: &Axis) -> Vec<Hold> {
    [Hold::Safety, Hold::NotEngaged]
        .into_iter()
        .filter(|k| panel.holds && ax.holds_of(*k).next().is_some())
        .collect()
}

/// Draws the mesh, the hold bands, the phase marks and the curves;
/// `at(f)` is the y value at fraction `f` of the height.
#[allow(clippy::too_many_arguments)]
fn draw_chart<'a, 'b, Y>(
    mut chart: ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, Y>>,
    panel: &Panel,
    ax: &Axis,
    label_phases: bool,
    (y0, y1): (f64, f64),
    at: impl Fn(f64) -> f64,
    y_fmt: &dyn Fn(&f64) -> String,
) -> anyhow::Result<()>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let t_end = ax.t_end_s;
    let x_fmt = move |v: &f64| fmt_tick(*v, t_end);
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(panel.y_desc.as_str())
        .x_label_formatter(&x_fmt)
        .y_label_formatter(y_fmt)
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(246, 246, 246))
        .draw()
        .map_err(pe)?;
    if panel.holds {
        // At least 0.3 % of the axis (a few pixels): a hold of two
        // planner cycles must show.
        let min_w = 0.003 * ax.t_end_s;
        for b in &ax.holds {
            let t1 = b.t1.max(b.t0 + min_w);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(b.t0, y0), (t1, y1)],
                    b.kind.shade().filled(),
                )))
                .map_err(pe)?;
        }
    }
    for (k, (t, name)) in ax.phases.iter().enumerate() {
        let style = GREY_.stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(vec![(*t, y0), (*t, y1)], 5, 4, style))
            .map_err(pe)?;
        if label_phases {
            // Alternate heights, so that close phase changes stay readable.
            let f = if k % 2 == 0 { 0.98 } else { 0.91 };
            let pos = (*t + 0.005 * ax.t_end_s, at(f));
            chart
                .draw_series(std::iter::once(Text::new(
                    name.to_string(),
                    pos,
                    (FONT, 12).into_font().color(&GREY_),
                )))
                .map_err(pe)?;
        }
    }
    for l in &panel.lines {
        let style = l.color.stroke_width(2);
        for seg in segments(&l.pts, panel.log_y) {
            if l.dashed {
                chart
                    .draw_series(DashedLineSeries::new(seg, 8, 5, style))
                    .map_err(pe)?;
            } else {
                chart.draw_series(LineSeries::new(seg, style)).map_err(pe)?;
            }
        }
    }
    Ok(())
}

/// The legend of `panel` in its column: one row per labelled curve, then
/// one per kind of hold shaded.
fn draw_legend(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
    ax: &Axis,
) -> anyhow::Result<()> {
    let mut y = 44;
    let text = |s: &str, y: i32| Text::new(s.to_string(), (36, y - 6), (FONT, 12).into_font());
    for l in panel.lines.iter().filter(|l| !l.label.is_empty()) {
        let style = l.color.stroke_width(2);
        if l.dashed {
            for x in [4, 20] {
                area.draw(&PathElement::new(vec![(x, y), (x + 10, y)], style))
                    .map_err(pe)?;
            }
        } else {
            area.draw(&PathElement::new(vec![(4, y), (30, y)], style))
                .map_err(pe)?;
        }
        area.draw(&text(&l.label, y)).map_err(pe)?;
        y += 20;
    }
    for kind in shaded(panel, ax) {
        area.draw(&Rectangle::new(
            [(4, y - 6), (30, y + 6)],
            kind.shade().filled(),
        ))
        .map_err(pe)?;
        area.draw(&text(kind.label(), y)).map_err(pe)?;
        y += 20;
    }
    Ok(())
}

/// A figure: its name (the first title line) and its columns of panels.
struct Figure {
    name: String,
    columns: Vec<Vec<Panel>>,
}

/// Draws `fig` into `root`: two title lines and the panels.
fn draw_figure(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    fig: &Figure,
    label: &RunLabel,
    ax: &Axis,
) -> anyhow::Result<()> {
    root.fill(&WHITE).map_err(pe)?;
    let (head, body) = root.split_vertically(TITLE_H);
    let (w, _) = head.dim_in_pixel();
    let centre = Pos::new(HPos::Center, VPos::Top);
    let x = (w / 2) as i32;
    head.draw(&Text::new(
        fig.name.clone(),
        (x, 8),
        TextStyle::from((FONT, 24).into_font()).pos(centre),
    ))
    .map_err(pe)?;
    head.draw(&Text::new(
        label.text(),
        (x, 42),
        (FONT, 16).into_font().color(&GREY_).pos(centre),
    ))
    .map_err(pe)?;
    let cols = fig.columns.len().max(1);
    let rows = fig.columns.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let cells = body.split_evenly((rows, cols));
    for (c, col) in fig.columns.iter().enumerate() {
        for (r, panel) in col.iter().enumerate() {
            draw_panel(&cells[r * cols + c], panel, ax, r == 0)?;
        }
    }
    Ok(())
}

/// The size of `fig`'s image, px.
fn figure_size(fig: &Figure) -> (u32, u32) {
    let rows = fig.columns.iter().map(Vec::len).max().unwrap_or(1).max(1);
    (
        COLUMN_W * fig.columns.len().max(1) as u32,
        TITLE_H + PANEL_H * rows as u32,
    )
}

/// Writes `fig` as a PNG file.
fn write_figure(path: &Path, fig: &Figure, label: &RunLabel, ax: &Axis) -> anyhow::Result<()> {
    let root = BitMapBackend::new(path, figure_size(fig)).into_drawing_area();
    draw_figure(&root, fig, label, ax)?;
    root.present().map_err(pe)?;
    Ok(())
}

fn hline(label: &str, v: f64, ax: &Axis) -> Line {
    Line::dashed(label, RED_, vec![(0.0, v), (ax.t_end_s, v)])
}

/// The joints the airframe lets move, with their indices: a joint whose
/// lower and upper limits are equal is locked.
fn free_joints(a: &Airframe) -> Vec<(usize, &Joint)> {
    a.arm
        .joints
        .iter()
        .enumerate()
        .filter(|(i, j)| *i < uam_msgs::MAX_JOINTS && !locked(j))
        .collect()
}

/// True when the airframe locks `j` (its limits are equal).
fn locked(j: &Joint) -> bool {
    j.limit_rad[0] == j.limit_rad[1]
}

/// What a figure of joints adds to its name about the locked joints.
fn locked_note(a: &Airframe) -> String {
    let names: Vec<String> = a
        .arm
        .joints
        .iter()
        .filter(|j| locked(j))
        .map(|j| format!("{} locked at {} rad", j.name, fmt_tick(j.limit_rad[0], 1.0)))
        .collect();
    if names.is_empty() {
        String::new()
    } else {
        format!(" ({}, not shown)", names.join(", "))
    }
}

/// The figures of a run.
fn figures(
    rec: &Recording,
    airframe: &Airframe,
    scenario: &Scenario,
    ax: &Axis,
) -> Vec<(&'static str, Figure)> {
    let locked = locked_note(airframe);
    vec![
        (
            "fig4_ee_target.png",
            Figure {
                name: "Fig. 4  End effector and target".into(),
                columns: vec![fig4(rec, scenario, ax)],
            },
        ),
        (
            "fig5_joints.png",
            Figure {
                name: format!("Fig. 5  Joint angles: measured, goal, limits{locked}"),
                columns: vec![fig5(rec, airframe, ax)],
            },
        ),
        (
            "fig6_quadrotor.png",
            Figure {
                name: "Fig. 6  Quadrotor: actual and integrated velocity reference".into(),
                columns: vec![fig6(rec, ax)],
            },
        ),
        (
            "fig7_references.png",
            Figure {
                name: format!("Fig. 7  HQP references with their bounds{locked}"),
                columns: fig7(rec, airframe, ax),
            },
        ),
        (
            "fig8_cog.png",
            Figure {
                name: "Fig. 8  CoG shift".into(),
                columns: vec![fig8(rec, ax)],
            },
        ),
    ]
}

/// Plots the paper's Figs. 4–8 of a run into `dir`, titled with `label`;
/// returns the files written.
pub fn plot_all(
    rec: &Recording,
    airframe: &Airframe,
    scenario: &Scenario,
    label: &RunLabel,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    font_ready()?;
    let ax = Axis::of(rec);
    let mut out = Vec::new();
    for (file, fig) in figures(rec, airframe, scenario, &ax) {
        let path = dir.join(file);
        write_figure(&path, &fig, label, &ax)?;
        out.push(path);
    }
    Ok(out)
}

/// Positions over time.
type Track = Vec<(f64, [f64; 3])>;

const XYZ: [&str; 3] = ["x", "y", "z"];

fn norm3(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// EE and target positions: ground truth, else the estimate.
fn ee_and_target(rec: &Recording, ax: &Axis) -> (Track, Track) {
    if rec.truth.is_empty() {
        rec.state
            .iter()
            .map(|r| {
                let t = ax.t(r.msg.header.stamp_ns);
                ((t, r.msg.ee_position_w_m), (t, r.msg.target_position_w_m))
            })
            .unzip()
    } else {
        rec.truth
            .iter()
            .map(|r| {
                let t = ax.t(r.msg.header.stamp_ns);
                ((t, r.msg.ee_position_w_m), (t, r.msg.target_position_w_m))
            })
            .unzip()
    }
}

/// A planner value of each status, NaN (a break) where the planner held.
fn planner_series(
    rec: &Recording,
    ax: &Axis,
    f: impl Fn(&PlannerStatus) -> f64,
) -> Vec<(f64, f64)> {
    rec.status
        .iter()
        .map(|r| {
            let v = if Hold::of(&r.msg).is_some() {
                f64::NAN
            } else {
                f(&r.msg)
            };
            (ax.t(r.msg.header.stamp_ns), v)
        })
        .collect()
}

fn fig4(rec: &Recording, scenario: &Scenario, ax: &Axis) -> Vec<Panel> {
    let (ee, target) = ee_and_target(rec, ax);
    let mut panels: Vec<Panel> = (0..3)
        .map(|i| {
            Panel::new(
                format!("(a{}) {}", i + 1, XYZ[i]),
                format!("{} (m)", XYZ[i]),
                vec![
                    Line::solid(
                        "end effector",
                        BLUE_,
                        ee.iter().map(|(t, p)| (*t, p[i])).collect(),
                    ),
                    Line::dashed(
                        "target",
                        RED_,
                        target.iter().map(|(t, p)| (*t, p[i])).collect(),
                    ),
                ],
            )
        })
        .collect();
    panels.push(fig4_error(rec, scenario, &ee, &target, ax));
    panels
}

/// The EE error panel: the distance of the EE to the grasp pose (the
/// target plus the mission's grasp offset), the planner's error to its
/// goal, and the grasp tolerance.
fn fig4_error(
    rec: &Recording,
    scenario: &Scenario,
    ee: &Track,
    target: &Track,
    ax: &Axis,
) -> Panel {
    let ph = &scenario.mission.phases;
    let off = ph.grasp_offset_m;
    let to_grasp = ee
        .iter()
        .zip(target)
        .map(|((t, e), (_, g))| {
            (
                *t,
                norm3([
                    g[0] + off[0] - e[0],
                    g[1] + off[1] - e[1],
                    g[2] + off[2] - e[2],
                ]),
            )
        })
        .collect();
    let tol = ph.grasp_tolerance_m;
    let tol_label = format!("grasp tolerance {} cm", fmt_tick(tol * 100.0, 1.0));
    Panel {
        log_y: true,
        ..Panel::new(
            "(b) EE error",
            "EE error (m)",
            vec![
                Line::solid("EE to grasp pose", BLUE_, to_grasp),
                Line::dashed(
                    "planner: EE to its goal",
                    GREEN_,
                    planner_series(rec, ax, |s| s.ee_error_m),
                ),
                Line::dashed(&tol_label, RED_, vec![(0.0, tol), (ax.t_end_s, tol)]),
            ],
        )
        .with_holds()
    }
}

fn fig5(rec: &Recording, a: &Airframe, ax: &Axis) -> Vec<Panel> {
    free_joints(a)
        .into_iter()
        .map(|(i, j)| {
            let series = |goal: bool| -> Vec<(f64, f64)> {
                rec.joint_state
                    .iter()
                    .filter(|r| (r.msg.count as usize) > i)
                    .map(|r| {
                        let v = if goal {
                            r.msg.goal_rad[i]
                        } else {
                            r.msg.q_rad[i]
                        };
                        (ax.t(r.msg.header.stamp_ns), v)
                    })
                    .collect()
            };
            Panel::new(
                j.name.clone(),
                format!("{} (rad)", j.name),
                vec![
                    Line::solid("measured", BLUE_, series(false)),
                    Line::dashed("reference (goal)", GREEN_, series(true)),
                    hline("limits", j.limit_rad[0], ax),
                    hline("", j.limit_rad[1], ax),
                ],
            )
        })
        .collect()
}
/// Actual body pose (truth, else estimate) as (t, [x, y, z, yaw]).
fn body_actual(rec: &Recording, ax: &Axis) -> Vec<(f64, [f64; 4])> {
    if rec.truth.is_empty() {
        rec.state
            .iter()
            .map(|r| {
                let p = r.msg.body_position_w_m;
                (
                    ax.t(r.msg.header.stamp_ns),
                    [p[0], p[1], p[2], r.msg.body_rpy_rad[2]],
                )
            })
            .collect()
    } else {
        rec.truth
            .iter()
            .map(|r| {
                let p = r.msg.body_position_w_m;
                (
                    ax.t(r.msg.header.stamp_ns),
                    [p[0], p[1], p[2], r.msg.body_rpy_rad[2]],
                )
            })
            .collect()
    }
}

/// The body-velocity references integrated from the actual pose at the
/// first reference (steps longer than 0.1 s, gaps, are not integrated).
fn body_reference(rec: &Recording, actual: &[(f64, [f64; 4])], ax: &Axis) -> Vec<(f64, [f64; 4])> {
    let Some(first) = rec.body_ref.first() else {
        return Vec::new();
    };
    let t_first = ax.t(first.msg.header.stamp_ns);
    let start = actual
        .iter()
        .find(|(t, _)| *t >= t_first)
        .or(actual.last())
        .map_or([0.0; 4], |(_, p)| *p);
    let mut pos = start;
    let mut prev_t = t_first;
    let mut out = vec![(t_first, pos)];
    for w in rec.body_ref.windows(2) {
        let t = ax.t(w[1].msg.header.stamp_ns);
        let dt = t - prev_t;
        if (0.0..=0.1).contains(&dt) {
            let m = &w[0].msg;
            let v = [
                m.velocity_w_mps[0],
                m.velocity_w_mps[1],
                m.velocity_w_mps[2],
                m.yaw_rate_radps,
            ];
            for k in 0..4 {
                if v[k].is_finite() {
                    pos[k] += v[k] * dt;
                }
            }
        }
        prev_t = t;
        out.push((t, pos));
    }
    out
}

/// Fig. 6's reference label: what the dashed curve is.
const INTEGRATED_REF: &str = "integrated velocity ref.";

fn fig6(rec: &Recording, ax: &Axis) -> Vec<Panel> {
    let actual = body_actual(rec, ax);
    let reference = body_reference(rec, &actual, ax);
    let names = ["x (m)", "y (m)", "z (m)", "yaw (rad)"];
    (0..4)
        .map(|i| {
            Panel::new(
                format!(
                    "({}) {}",
                    (b'a' + i as u8) as char,
                    names[i].split(' ').next().unwrap_or("")
                ),
                names[i],
                vec![
                    Line::solid(
                        "actual",
                        BLUE_,
                        actual.iter().map(|(t, p)| (*t, p[i])).collect(),
                    ),
                    Line::dashed(
                        INTEGRATED_REF,
                        ORANGE_,
                        reference.iter().map(|(t, p)| (*t, p[i])).collect(),
                    ),
                ],
            )
        })
        .collect()
}

fn fig7(rec: &Recording, a: &Airframe, ax: &Axis) -> Vec<Vec<Panel>> {
    let joints = free_joints(a)
        .into_iter()
        .map(|(i, j)| {
            let pts = rec
                .joint_ref
                .iter()
                .filter(|r| (r.msg.count as usize) > i)
                .map(|r| (ax.t(r.msg.header.stamp_ns), r.msg.qdot_radps[i]))
                .collect();
            Panel::new(
                format!("(a) {} rate", j.name),
                format!("dq{}/dt (rad/s)", i + 1),
                vec![
                    Line::solid("reference", BLUE_, pts),
                    hline("bounds", j.velocity_radps[0], ax),
                    hline("", j.velocity_radps[1], ax),
                ],
            )
            .with_holds()
        })
        .collect();
    let v = a.body.velocity_mps;
    let bounds = [v[0], v[1], v[2], a.body.yaw_rate_radps];
    let names = ["vx (m/s)", "vy (m/s)", "vz (m/s)", "yaw rate (rad/s)"];
    let body = (0..4)
        .map(|k| {
            let pts = rec
                .body_ref
                .iter()
                .map(|r| {
                    let m = &r.msg;
                    let x = if k < 3 {
                        m.velocity_w_mps[k]
                    } else {
                        m.yaw_rate_radps
                    };
                    (ax.t(m.header.stamp_ns), x)
                })
                .collect();
            Panel::new(
                format!("(b) {}", names[k].split(" (").next().unwrap_or("")),
                names[k],
                vec![
                    Line::solid("reference", BLUE_, pts),
                    hline("bounds", bounds[k][0], ax),
                    hline("", bounds[k][1], ax),
                ],
            )
            .with_holds()
        })
        .collect();
    vec![joints, body]
}

fn fig8(rec: &Recording, ax: &Axis) -> Vec<Panel> {
    let truth = rec
        .truth
        .iter()
        .map(|r| (ax.t(r.msg.header.stamp_ns), r.msg.cog_shift_m))
        .collect();
    vec![
        Panel::new(
            "(a) horizontal CoG shift of the arm",
            "CoG shift (m)",
            vec![
                Line::solid("ground truth", BLUE_, truth),
                Line::dashed(
                    "planner",
                    GREEN_,
                    planner_series(rec, ax, |s| s.cog_shift_m),
                ),
            ],
        )
        .with_holds(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_record::synthetic;

    fn paper() -> (Airframe, Scenario) {
        let a = Airframe::paper();
        let s = Scenario::paper(Some(&a)).unwrap();
        (a, s)
    }

    fn label() -> RunLabel {
        RunLabel {
            run: "r1".into(),
            mode: "paper".into(),
            scenario: "grasp-moving-target".into(),
        }
    }

    #[test]
    fn writes_five_pngs() {
        let dir = tempfile::tempdir().unwrap();
        let (a, s) = paper();
        let files = plot_all(&synthetic::recording(), &a, &s, &label(), dir.path()).unwrap();
        assert_eq!(files.len(), 5);
        for f in &files {
            let bytes = std::fs::read(f).unwrap();
            assert!(
                bytes.len() > 10_000,
                "{}: {} bytes",
                f.display(),
                bytes.len()
            );
            assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display());
        }
        let names: Vec<String> = files
            .iter()
            .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert!(names.contains(&"fig7_references.png".to_string()));
        if let Ok(keep) = std::env::var("UAM_KEEP_PLOTS") {
            for f in &files {
                std::fs::copy(f, Path::new(&keep).join(f.file_name().unwrap())).unwrap();
            }
        }
    }

    #[test]
    fn an_empty_recording_still_plots() {
        let dir = tempfile::tempdir().unwrap();
        let (a, s) = paper();
        let files = plot_all(&Recording::default(), &a, &s, &label(), dir.path()).unwrap();
        assert_eq!(files.len(), 5);
    }

    #[test]
    fn the_integrated_reference_follows_the_velocity() {
        let rec = synthetic::recording();
        let ax = Axis::of(&rec);
        let actual = body_actual(&rec, &ax);
        let r = body_reference(&rec, &actual, &ax);
        // vx: 0.5 m/s for 3 s, 0.2 m/s for 2.5 s, 0.1 m/s for 4.5 s.
        let dx = r.last().unwrap().1[0] - r[0].1[0];
        assert!((dx - (1.5 + 0.5 + 0.45)).abs() < 0.02, "{dx}");
        assert_eq!(ax.phases.len(), 4);
        assert!((ax.phases[0].0 - 10.0).abs() < 1e-9);
        let figs = figures(&rec, &Airframe::paper(), &paper().1, &ax);
        let fig6 = &figs[2].1;
        assert!(
            fig6.name.contains("integrated velocity reference"),
            "{}",
            fig6.name
        );
        for p in &fig6.columns[0] {
            assert_eq!(p.lines[1].label, INTEGRATED_REF);
        }
    }

    #[test]
    fn tick_labels_never_print_negative_zero() {
        assert_eq!(fmt_tick(-0.0, 1.0), "0");
        assert_eq!(fmt_tick(-1e-17, 2.0), "0");
        assert_eq!(fmt_tick(-0.004, 2.0), "0");
        assert_eq!(fmt_tick(-0.25, 2.7), "-0.25");
        assert_eq!(fmt_tick(0.5, 2.7), "0.5");
        assert_eq!(fmt_tick(10.0, 32.0), "10");
        assert_eq!(fmt_tick(-0.0125, 0.05), "-0.0125");
        assert_eq!(fmt_log(0.02), "0.02");
        assert_eq!(fmt_log(0.001), "0.001");
        assert_eq!(fmt_log(2.0), "2");
        // The ticks plotters picks on ranges around zero, as drawn.
        for (lo, hi) in [(-0.45, 0.45), (-0.2161, 0.2161), (-1e-3, 3e-3), (-2.0, 0.1)] {
            let r: RangedCoordf64 = (lo..hi).into();
            let ticks = r.key_points(10usize);
            assert!(ticks.len() > 2);
            for v in ticks {
                let s = fmt_tick(v, hi - lo);
                assert_ne!(s, "-0");
                assert!(
                    (s.parse::<f64>().unwrap() - v).abs() <= 0.01 * (hi - lo),
                    "{v} -> {s}"
                );
            }
        }
    }

    #[test]
    fn fig4_has_the_ee_error_with_the_grasp_tolerance() {
        let rec = synthetic::recording();
        let ax = Axis::of(&rec);
        let (a, s) = paper();
        let figs = figures(&rec, &a, &s, &ax);
        let panels = &figs[0].1.columns[0];
        assert_eq!(panels.len(), 4);
        let err = &panels[3];
        assert!(err.log_y && err.holds);
        let tol = err
            .lines
            .iter()
            .find(|l| l.label.contains("grasp tolerance"))
            .expect("a tolerance line");
        assert_eq!(tol.label, "grasp tolerance 2 cm");
        assert!(tol.pts.iter().all(|p| p.1 == 0.02));
        assert_eq!(tol.pts.last().unwrap().0, ax.t_end_s);
        // The EE to the target, from the ground truth (the synthetic EE
        // trails the target by 2.2 m · exp(-(t - 10) / 1.6) in x and a
        // tenth of that in z).
        let ee = &err.lines[0];
        let (t, e) = ee.pts[1200];
        let d = 2.2 * (-(t - 10.0) / 1.6f64).exp();
        assert!((e - d * 1.01f64.sqrt()).abs() < 1e-9, "{t}: {e}");
        // The planner's own error where it planned.
        assert!(err.lines[1].pts.iter().all(|p| p.1 == 0.5));
        // The tolerance lies inside the log axis.
        let (y0, y1) = log_range(&err.lines);
        assert!(y0 < 0.02 && 0.02 < y1, "{y0} {y1}");
    }

    #[test]
    fn locked_joints_are_left_out_and_named() {
        let rec = synthetic::recording();
        let ax = Axis::of(&rec);
        let (a, s) = paper();
        let figs = figures(&rec, &a, &s, &ax);
        let titles = |f: &Figure, c: usize| -> Vec<String> {
            f.columns[c].iter().map(|p| p.title.clone()).collect()
        };
        assert_eq!(titles(&figs[1].1, 0), ["q2", "q3", "q4"]);
        assert_eq!(
            titles(&figs[3].1, 0),
            ["(a) q2 rate", "(a) q3 rate", "(a) q4 rate"]
        );
        assert_eq!(figs[3].1.columns[0][0].y_desc, "dq2/dt (rad/s)");
        for f in [&figs[1].1, &figs[3].1] {
            assert!(
                f.name.contains("q1 locked at 0 rad, not shown"),
                "{}",
                f.name
            );
        }
        // Unlocked, q1 is plotted and nothing is said.
        let mut free = a.clone();
        free.arm.joints[0].limit_rad = [-1.0, 1.0];
        let figs = figures(&rec, &free, &s, &ax);
        assert_eq!(titles(&figs[1].1, 0), ["q1", "q2", "q3", "q4"]);
        assert!(!figs[1].1.name.contains("locked"), "{}", figs[1].1.name);
    }

    /// Renders one panel of `w` × `h` px into an RGB buffer.
    fn render(panel: &Panel, ax: &Axis, w: u32, h: u32) -> Vec<u8> {
        font_ready().unwrap();
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            root.fill(&WHITE).unwrap();
            draw_panel(&root, panel, ax, true).unwrap();
            root.present().unwrap();
        }
        buf
    }

    /// The columns left of `x_max` that hold a pixel of `c`.
    fn columns_with(buf: &[u8], w: u32, x_max: u32, c: RGBColor) -> usize {
        (0..x_max)
            .filter(|x| {
                buf.chunks(3 * w as usize).any(|row| {
                    let p = &row[3 * *x as usize..3 * *x as usize + 3];
                    p == [c.0, c.1, c.2]
                })
            })
            .count()
    }

    #[test]
    fn legends_never_cover_the_data() {
        let rec = synthetic::recording();
        let ax = Axis::of(&rec);
        let full = |v: f64| vec![(0.0, v), (ax.t_end_s, v)];
        // Curves along the top and the bottom edge, through every corner a
        // legend inside the plot could take.
        let top = RGBColor(1, 2, 250);
        let bottom = RGBColor(250, 2, 1);
        let panel = Panel::new(
            "edges",
            "y",
            vec![
                Line::solid("a curve along the top edge", top, full(1.0)),
                Line::solid("a curve along the bottom", bottom, full(-1.0)),
                Line::solid("a middle one", GREEN_, full(0.0)),
            ],
        );
        let (w, h) = (1000, 260);
        let buf = render(&panel, &ax, w, h);
        // The plotting area: the panel less the legend column, the y
        // labels (62 px) and the margins (8 px each side).
        let plot_w = (w - LEGEND_W - 62 - 16) as usize;
        for c in [top, bottom] {
            let n = columns_with(&buf, w, w - LEGEND_W, c);
            assert!(n + 4 >= plot_w, "{c:?}: {n} of {plot_w} columns");
        }
        // The legend is drawn, in its column.
        assert!(columns_with(&buf, w, w, top) > columns_with(&buf, w, w - LEGEND_W, top));
    }

    /// The synthetic recording with a two-cycle safety hold at 5 s and the
    /// autopilot not engaged for the first 0.5 s.
    fn with_holds() -> Recording {
        let mut rec = synthetic::recording();
        for (k, r) in rec.status.iter_mut().enumerate() {
            if k < 50 {
                r.msg.flags |= FLAG_AUTOPILOT_HOLD;
                r.msg.cog_shift_m = 0.0;
            }
            if (500..502).contains(&k) {
                r.msg.flags |= FLAG_SAFETY_HOLD;
                r.msg.published = 0;
                r.msg.skip_reason = uam_msgs::SkipReason::SolverFailed.into();
                r.msg.cog_shift_m = 0.0;
                r.msg.ee_error_m = 0.0;
            }
        }
        for r in &mut rec.joint_ref[500..502] {
            r.msg.qdot_radps = [0.0; uam_msgs::MAX_JOINTS];
        }
        rec
    }

    #[test]
    fn holds_are_bands_and_break_the_planner_lines() {
        let rec = with_holds();
        let ax = Axis::of(&rec);
        let bands: Vec<(f64, f64, Hold)> = ax.holds.iter().map(|b| (b.t0, b.t1, b.kind)).collect();
        assert_eq!(bands.len(), 2, "{bands:?}");
        let near = |x: f64, y: f64| (x - y).abs() < 1e-9;
        assert!(near(bands[0].0, 0.0) && near(bands[0].1, 0.5), "{bands:?}");
        assert_eq!(bands[0].2, Hold::NotEngaged);
        assert!(near(bands[1].0, 5.0) && near(bands[1].1, 5.02), "{bands:?}");
        assert_eq!(bands[1].2, Hold::Safety);
        let (a, s) = paper();
        let figs = figures(&rec, &a, &s, &ax);
        let fig8 = &figs[4].1.columns[0][0];
        assert!(fig8.holds);
        let planner = &fig8.lines[1];
        assert_eq!(planner.label, "planner");
        // No 0 drawn: the line breaks at each hold.
        assert!(planner.pts.iter().all(|p| p.1 != 0.0));
        let segs = segments(&planner.pts, false);
        assert_eq!(segs.len(), 2);
        assert!((segs[0][0].0 - 0.5).abs() < 1e-9);
        assert!((segs[0].last().unwrap().0 - 4.99).abs() < 1e-9);
        assert!((segs[1][0].0 - 5.02).abs() < 1e-9);
        // The EE error panel's planner line too.
        let err = &figs[0].1.columns[0][3];
        assert_eq!(segments(&err.lines[1].pts, true).len(), 2);
        assert!(figs[3].1.columns.iter().flatten().all(|p| p.holds));
    }

    #[test]
    fn a_two_cycle_hold_shows_in_fig7() {
        let rec = with_holds();
        let ax = Axis::of(&rec);
        let (a, s) = paper();
        let figs = figures(&rec, &a, &s, &ax);
        let q2 = &figs[3].1.columns[0][0];
        let (w, h) = (1000, 260);
        let buf = render(q2, &ax, w, h);
        let plot = w - LEGEND_W;
        // 20 ms of 20 s is under a pixel; the band is drawn wider.
        let n = columns_with(&buf, w, plot, SAFETY_SHADE);
        assert!((2..=6).contains(&n), "{n} columns");
        // The autopilot's 0.5 s: about 2.5 % of the plot.
        let m = columns_with(&buf, w, plot, ENGAGE_SHADE);
        assert!((10..=30).contains(&m), "{m} columns");
        // Both kinds are in the legend column.
        assert!(columns_with(&buf, w, w, SAFETY_SHADE) > n);
        // And a plot without holds has none.
        let buf = render(&figs[2].1.columns[0][0], &ax, w, h);
        assert_eq!(columns_with(&buf, w, w, SAFETY_SHADE), 0);
        if let Ok(keep) = std::env::var("UAM_KEEP_PLOTS") {
            for (file, fig) in figures(&rec, &a, &s, &ax) {
                let path = Path::new(&keep).join(format!("holds_{file}"));
                write_figure(&path, &fig, &label(), &ax).unwrap();
            }
        }
    }

    #[test]
    fn titles_name_the_run_mode_and_scenario() {
        let (_, s) = paper();
        let info = synthetic::run_info("nsb", 8.0);
        let l = RunLabel::of(Path::new("/tmp/runs/r42"), &info, &s);
        assert_eq!(l.run, "r42");
        let text = l.text();
        assert!(text.contains("run r42"), "{text}");
        assert!(text.contains("mode nsb"), "{text}");
        assert!(text.contains("scenario grasp-moving-target"), "{text}");
        // A relative folder is named by its absolute path's last part.
        let here = RunLabel::of(Path::new("."), &info, &s);
        let cwd = std::env::current_dir().unwrap();
        assert_eq!(here.run, cwd.file_name().unwrap().to_string_lossy());
    }
}
