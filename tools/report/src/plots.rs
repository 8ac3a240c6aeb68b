//! PNG plots of a run, after the paper's Figs. 4–8, against sim time (s
//! from the run's first sim stamp). Phase changes reported by the planner
//! are drawn as grey dashed vertical lines.
//!
//! | file | what |
//! |---|---|
//! | `fig4_ee_target.png` | EE and target x, y, z (ground truth, else the estimate) |
//! | `fig5_joints.png` | measured joint angles, the goals written to the servos, the limits |
//! | `fig6_quadrotor.png` | body x, y, z, yaw and the integrated body-velocity reference |
//! | `fig7_references.png` | (a) joint-rate and (b) body-velocity references with their bounds |
//! | `fig8_cog.png` | CoG shift: ground truth and the planner's value |
//!
//! Text is drawn with the DejaVu Sans font built into the binary, so no
//! system fonts are needed.

use anyhow::anyhow;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use uam_config::{Airframe, Scenario};
use uam_msgs::Phase;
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

/// One curve of a panel.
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

/// One chart: a title, a y-axis label and its curves.
struct Panel {
    title: String,
    y_desc: String,
    lines: Vec<Line>,
}

/// Time axis and phase marks shared by the panels of a run.
struct Axis {
    t0_ns: u64,
    t_end_s: f64,
    phases: Vec<(f64, &'static str)>,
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
        ax
    }

    /// Seconds from the first stamp.
    fn t(&self, stamp_ns: u64) -> f64 {
        (stamp_ns as i128 - self.t0_ns as i128) as f64 * 1e-9
    }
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

/// Draws one panel into `area`; `label_phases` writes the phase names.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &Panel,
    ax: &Axis,
    label_phases: bool,
) -> anyhow::Result<()> {
    let (y0, y1) = y_range(&panel.lines);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 18))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..ax.t_end_s, y0..y1)
        .map_err(pe)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(panel.y_desc.as_str())
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 14))
        .light_line_style(RGBColor(246, 246, 246))
        .draw()
        .map_err(pe)?;
    for (k, (t, name)) in ax.phases.iter().enumerate() {
        let style = GREY_.stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(vec![(*t, y0), (*t, y1)], 5, 4, style))
            .map_err(pe)?;
        if label_phases {
            // Alternate heights, so that close phase changes stay readable.
            let dy = if k % 2 == 0 { 0.02 } else { 0.09 };
            let pos = (*t + 0.005 * ax.t_end_s, y1 - dy * (y1 - y0));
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
        let pts = l.pts.iter().copied().filter(|p| p.1.is_finite());
        let style = l.color.stroke_width(2);
        let anno = if l.dashed {
            chart
                .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                .map_err(pe)?
        } else {
            chart.draw_series(LineSeries::new(pts, style)).map_err(pe)?
        };
        if !l.label.is_empty() {
            let c = l.color;
            anno.label(l.label.as_str()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
            });
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font((FONT, 12))
        .draw()
        .map_err(pe)?;
    Ok(())
}

/// Draws `cols` columns of panels into one PNG file, with a title.
fn figure(path: &Path, title: &str, columns: &[Vec<Panel>], ax: &Axis) -> anyhow::Result<()> {
    let rows = columns.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let w = 1000 * columns.len().max(1) as u32;
    let h = 60 + 260 * rows as u32;
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(pe)?;
    let body = root.titled(title, (FONT, 24)).map_err(pe)?;
    let cells = body.split_evenly((rows, columns.len().max(1)));
    for (c, col) in columns.iter().enumerate() {
        for (r, panel) in col.iter().enumerate() {
            let area = &cells[r * columns.len() + c];
            draw_panel(area, panel, ax, r == 0)?;
        }
    }
    root.present().map_err(pe)?;
    Ok(())
}

fn hline(label: &str, v: f64, ax: &Axis) -> Line {
    Line::dashed(label, RED_, vec![(0.0, v), (ax.t_end_s, v)])
}

/// Plots the paper's Figs. 4–8 of a run into `dir`; returns the files written.
pub fn plot_all(
    rec: &Recording,
    airframe: &Airframe,
    _scenario: &Scenario,
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    font_ready()?;
    let ax = Axis::of(rec);
    let mut out = Vec::new();
    let mut emit = |name: &str, title: &str, cols: Vec<Vec<Panel>>| -> anyhow::Result<()> {
        let path = dir.join(name);
        figure(&path, title, &cols, &ax)?;
        out.push(path);
        Ok(())
    };
    emit(
        "fig4_ee_target.png",
        "End effector and target",
        vec![fig4(rec, &ax)],
    )?;
    emit(
        "fig5_joints.png",
        "Joint angles: measured, goal, limits",
        vec![fig5(rec, airframe, &ax)],
    )?;
    emit(
        "fig6_quadrotor.png",
        "Quadrotor: actual and reference",
        vec![fig6(rec, &ax)],
    )?;
    emit(
        "fig7_references.png",
        "HQP references with their bounds",
        fig7(rec, airframe, &ax),
    )?;
    emit("fig8_cog.png", "CoG shift", vec![fig8(rec, &ax)])?;
    Ok(out)
}

/// Positions over time.
type Track = Vec<(f64, [f64; 3])>;

const XYZ: [&str; 3] = ["x", "y", "z"];

fn fig4(rec: &Recording, ax: &Axis) -> Vec<Panel> {
    let (ee, target): (Track, Track) = if rec.truth.is_empty() {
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
    };
    (0..3)
        .map(|i| Panel {
            title: format!("(a{}) {}", i + 1, XYZ[i]),
            y_desc: format!("{} (m)", XYZ[i]),
            lines: vec![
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
        })
        .collect()
}

fn fig5(rec: &Recording, a: &Airframe, ax: &Axis) -> Vec<Panel> {
    a.arm
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let has = |count: u64| (count as usize) > i && i < uam_msgs::MAX_JOINTS;
            let series = |goal: bool| -> Vec<(f64, f64)> {
                rec.joint_state
                    .iter()
                    .filter(|r| has(r.msg.count))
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
            Panel {
                title: j.name.clone(),
                y_desc: format!("{} (rad)", j.name),
                lines: vec![
                    Line::solid("measured", BLUE_, series(false)),
                    Line::dashed("reference (goal)", GREEN_, series(true)),
                    hline("limits", j.limit_rad[0], ax),
                    hline("", j.limit_rad[1], ax),
                ],
            }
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

fn fig6(rec: &Recording, ax: &Axis) -> Vec<Panel> {
    let actual = body_actual(rec, ax);
    let reference = body_reference(rec, &actual, ax);
    let names = ["x (m)", "y (m)", "z (m)", "yaw (rad)"];
    (0..4)
        .map(|i| Panel {
            title: format!(
                "({}) {}",
                (b'a' + i as u8) as char,
                names[i].split(' ').next().unwrap_or("")
            ),
            y_desc: names[i].into(),
            lines: vec![
                Line::solid(
                    "actual",
                    BLUE_,
                    actual.iter().map(|(t, p)| (*t, p[i])).collect(),
                ),
                Line::dashed(
                    "reference",
                    ORANGE_,
                    reference.iter().map(|(t, p)| (*t, p[i])).collect(),
                ),
            ],
        })
        .collect()
}

fn fig7(rec: &Recording, a: &Airframe, ax: &Axis) -> Vec<Vec<Panel>> {
    let joints = a
        .arm
        .joints
        .iter()
        .enumerate()
        .map(|(i, j)| {
            let pts = rec
                .joint_ref
                .iter()
                .filter(|r| (r.msg.count as usize) > i && i < uam_msgs::MAX_JOINTS)
                .map(|r| (ax.t(r.msg.header.stamp_ns), r.msg.qdot_radps[i]))
                .collect();
            Panel {
                title: format!("(a) {} rate", j.name),
                y_desc: format!("dq{}/dt (rad/s)", i + 1),
                lines: vec![
                    Line::solid("reference", BLUE_, pts),
                    hline("bounds", j.velocity_radps[0], ax),
                    hline("", j.velocity_radps[1], ax),
                ],
            }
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
            Panel {
                title: format!("(b) {}", names[k].split(" (").next().unwrap_or("")),
                y_desc: names[k].into(),
                lines: vec![
                    Line::solid("reference", BLUE_, pts),
                    hline("bounds", bounds[k][0], ax),
                    hline("", bounds[k][1], ax),
                ],
            }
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
    let planner = rec
        .status
        .iter()
        .map(|r| (ax.t(r.msg.header.stamp_ns), r.msg.cog_shift_m))
        .collect();
    vec![Panel {
        title: "(a) horizontal CoG shift of the arm".into(),
        y_desc: "CoG shift (m)".into(),
        lines: vec![
            Line::solid("ground truth", BLUE_, truth),
            Line::dashed("planner", GREEN_, planner),
        ],
    }]
}

#[cfg(test)]
mod tests {
    use super::*;
    use uam_record::synthetic;

    #[test]
    fn writes_five_pngs() {
        let dir = tempfile::tempdir().unwrap();
        let a = Airframe::paper();
        let s = Scenario::paper(Some(&a)).unwrap();
        let files = plot_all(&synthetic::recording(), &a, &s, dir.path()).unwrap();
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
        let a = Airframe::paper();
        let s = Scenario::paper(Some(&a)).unwrap();
        let files = plot_all(&Recording::default(), &a, &s, dir.path()).unwrap();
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
    }
}
