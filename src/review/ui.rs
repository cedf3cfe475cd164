//! Drawing the review UI from [`App`] state: the attempt list, the attempt view (depth frame in
//! half-block cells, the object cloud from above and from the side with the fitness as colour and
//! the chosen grasp as the gripper's outline, the gripper-width trace, the numbers), the
//! statistics, the help overlay and the input pop-ups. Reads state, changes none (but the list's
//! scroll position, returned for mouse hits).

use ratatui::{
    Frame,
    buffer::Buffer,
    layout::{Alignment, Constraint, Layout, Rect},
    style::{Color, Modifier, Style},
    symbols::Marker,
    text::{Line, Span},
    widgets::{
        Axis, Block, Cell, Chart, Clear, Dataset, GraphType, Paragraph, Row, Table, Widget, Wrap,
        canvas::{Canvas, Line as CLine, Points},
    },
};

use super::{
    app::{App, Input, RowRef, Screen},
    keys::BINDINGS,
    marks::{DepthMarks, depth_marks, workspace_edges},
};
use crate::{
    grasp::gripper::Gripper,
    log::{Attempt, DepthImage},
    replay::AttemptReplay,
    stats::Rate,
};

/// Where the list's rows start on screen and which entry is first (for mouse clicks).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ListGeometry {
    pub top: u16,
    pub offset: usize,
}

/// Draws everything.
pub fn draw(f: &mut Frame, app: &App) -> ListGeometry {
    let [header, body, footer] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Min(0),
        Constraint::Length(1),
    ])
    .areas(f.area());
    draw_header(f, app, header);
    let geometry = match app.screen {
        Screen::List => draw_list(f, app, body),
        Screen::Attempt => {
            draw_attempt(f, app, body);
            ListGeometry::default()
        }
        Screen::Stats => {
            draw_stats(f, app, body);
            ListGeometry::default()
        }
    };
    draw_footer(f, app, footer);
    match &app.input {
        Input::Class(i) => draw_class_picker(f, app, *i),
        Input::Note(s) => draw_note(f, s),
        Input::None => {}
    }
    if app.help {
        draw_help(f);
    }
    geometry
}

fn tab(name: &str, on: bool) -> Span<'static> {
    if on {
        Span::styled(format!(" {name} "), Style::new().reversed().bold())
    } else {
        Span::raw(format!(" {name} "))
    }
}

fn draw_header(f: &mut Frame, app: &App, area: Rect) {
    let labelled = app
        .rows
        .iter()
        .filter(|r| app.label(**r).verdict.is_some())
        .count();
    let p = &app.progress;
    let inference = match (&p.error, p.total) {
        (Some(e), _) => format!("inference: {e}"),
        (None, 0) => "inference: off".to_string(),
        (None, t) if p.done >= t => format!("inference: {t}/{t} done"),
        (None, t) => format!("inference: {}/{t} running", p.done),
    };
    // Which model's predictions are shown, when there is more than one (m switches).
    let inference = match (app.shown_model(), app.models.names.len()) {
        (Some(name), n) if n > 1 => {
            format!("{inference}  model {}/{n}: {name}", app.models.shown + 1)
        }
        _ => inference,
    };
    let loading = if app.loading.finished() {
        String::new()
    } else {
        format!("opening logs {}/{}  ", app.loading.done, app.loading.total)
    };
    let mut spans = vec![
        Span::styled("graspcaps review", Style::new().bold()),
        Span::raw(format!(
            "  {} attempts, {labelled} labelled  {loading}{inference}  ",
            app.rows.len()
        )),
        tab("1 List", app.screen == Screen::List),
        tab("2 Attempt", app.screen == Screen::Attempt),
        tab("3 Stats", app.screen == Screen::Stats),
    ];
    let unsaved = app.logs.iter().filter(|l| !l.saving()).count();
    if unsaved > 0 {
        spans.insert(
            1,
            Span::styled(
                format!(" LABELS NOT SAVED ({unsaved} of {} logs) ", app.logs.len()),
                Style::new().fg(Color::White).bg(Color::Red).bold(),
            ),
        );
    }
    let line = Line::from(spans);
    f.render_widget(Paragraph::new(line), area);
}

fn draw_footer(f: &mut Frame, app: &App, area: Rect) {
    let text = match app.messages.last() {
        Some(m) => Span::styled(m.clone(), Style::new().fg(Color::Yellow)),
        None => Span::raw(
            "? help  q quit  j/k move  s/f/x label  a accept suggestion  c class  t note  u/r undo/redo  v/C/S filter",
        ),
    };
    f.render_widget(Paragraph::new(Line::from(text)), area);
}

fn verdict_text(app: &App, r: RowRef) -> String {
    app.label(r)
        .verdict
        .map_or("-".to_string(), |v| v.name().to_string())
}

fn pct(r: &Rate) -> String {
    match (r.rate, r.low, r.high) {
        (Some(p), Some(lo), Some(hi)) => format!(
            "{:>5.1}% [{:>5.1}, {:>5.1}]",
            p * 100.0,
            lo * 100.0,
            hi * 100.0
        ),
        _ => "    -".to_string(),
    }
}

fn file_name(app: &App, r: RowRef) -> String {
    app.logs[r.log]
        .log
        .path()
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn draw_list(f: &mut Frame, app: &App, area: Rect) -> ListGeometry {
    let [filter, table] = Layout::vertical([Constraint::Length(1), Constraint::Min(0)]).areas(area);
    let fl = &app.filter;
    f.render_widget(
        Paragraph::new(format!(
            "filter: outcome {} (v)  class {} (C)  scenario {} (S)  showing {} of {}",
            fl.outcome.name(),
            fl.class.as_deref().unwrap_or("any"),
            fl.scenario.as_deref().unwrap_or("any"),
            app.visible.len(),
            app.rows.len()
        )),
        filter,
    );
    let header = Row::new([
        "log",
        "#",
        "scenario",
        "true class",
        "predicted (votes)",
        "quality",
        "recorded",
        "label",
        "note",
    ])
    .style(Style::new().bold());
    let inner_rows = table.height.saturating_sub(3) as usize; // borders and header
    let offset = if inner_rows == 0 {
        0
    } else {
        app.selected.saturating_sub(inner_rows - 1)
    };
    let rows: Vec<Row> = app
        .visible
        .iter()
        .enumerate()
        .skip(offset)
        .take(inner_rows.max(1))
        .map(|(i, k)| {
            let r = app.rows[*k];
            let a = app.attempt(r);
            let pred = app.prediction(r);
            let predicted = match pred {
                Some(p) => match &p.predicted_class {
                    Some(c) => format!(
                        "{c} ({})",
                        p.votes.iter().find(|(n, _)| n == c).map_or(0, |v| v.1)
                    ),
                    None => "error".into(),
                },
                None => "...".into(),
            };
            let quality = pred
                .and_then(|p| p.grasp.as_ref())
                .map_or("-".into(), |g| format!("{:.2}", g.quality));
            let style = if i == app.selected {
                Style::new().reversed()
            } else {
                Style::new()
            };
            Row::new(vec![
                Cell::from(file_name(app, r)),
                Cell::from(a.attempt.to_string()),
                Cell::from(a.scenario.clone().unwrap_or_else(|| "-".into())),
                Cell::from(app.true_class(r).unwrap_or_else(|| "-".into())),
                Cell::from(predicted),
                Cell::from(quality),
                // "in progress" in the attempt view; the column is 8 wide.
                Cell::from(if a.in_progress {
                    "ongoing".to_string()
                } else {
                    a.outcome.map_or("-".into(), |o| o.to_string())
                }),
                Cell::from(verdict_text(app, r)),
                Cell::from(if app.label(r).note.is_some() { "*" } else { "" }),
            ])
            .style(style)
        })
        .collect();
    let widths = [
        Constraint::Min(10),
        Constraint::Length(4),
        Constraint::Length(9),
        Constraint::Length(19),
        Constraint::Length(24),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(4),
    ];
    f.render_widget(
        Table::new(rows, widths)
            .header(header)
            .block(Block::bordered().title("Attempts")),
        table,
    );
    ListGeometry {
        top: table.y + 2,
        offset,
    }
}

/// Colour for a value in [0, 1]: blue (low) through green to red (high).
pub fn heat(v: f32) -> Color {
    let v = v.clamp(0.0, 1.0);
    let (r, g, b) = if v < 0.5 {
        let t = v * 2.0;
        (0.0, t, 1.0 - t)
    } else {
        let t = (v - 0.5) * 2.0;
        (t, 1.0 - t, 0.0)
    };
    Color::Rgb((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// A depth frame drawn with half-block cells: each cell shows two pixels (upper as foreground
/// of '▀', lower as background), near in warm colours, far in cool ones, no reading black; with
/// `marks`, the half-cells holding the workspace box's edges in yellow, the classified segment's
/// pixels in white and the robot's in magenta.
pub struct DepthFrame<'a> {
    pub depth: &'a DepthImage,
    pub marks: Option<&'a DepthMarks>,
}

/// The colour of each marked half-cell of an `area` showing a `width` x `height` frame.
fn marked_cells(
    marks: &DepthMarks,
    (width, height): (u32, u32),
    area: Rect,
) -> std::collections::HashMap<(u16, u32), Color> {
    let mut out = std::collections::HashMap::new();
    let layers = [
        (&marks.workspace, Color::Yellow),
        (&marks.segment, Color::White),
        (&marks.robot, Color::Magenta),
    ];
    for (pixels, colour) in layers {
        for &(u, v) in pixels {
            let x = (u as u64 * area.width as u64 / width.max(1) as u64) as u16;
            let y = (v as u64 * area.height as u64 * 2 / height.max(1) as u64) as u32;
            out.insert((x, y), colour);
        }
    }
    out
}

impl Widget for DepthFrame<'_> {
    fn render(self, area: Rect, buf: &mut Buffer) {
        let d = self.depth;
        if area.width == 0 || area.height == 0 || d.width == 0 || d.height == 0 {
            return;
        }
        let valid: Vec<f32> = d
            .depth_m
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let lo = valid.iter().cloned().fold(f32::MAX, f32::min);
        let hi = valid.iter().cloned().fold(f32::MIN, f32::max);
        let span = (hi - lo).max(1e-3);
        let marked = self
            .marks
            .map(|m| marked_cells(m, (d.width, d.height), area))
            .unwrap_or_default();
        let px = |x: u16, y: u32| -> Color {
            if let Some(c) = marked.get(&(x, y)) {
                return *c;
            }
            let u = (x as u32 * d.width / area.width as u32).min(d.width - 1);
            let v = (y * d.height / (area.height as u32 * 2)).min(d.height - 1);
            let z = d.depth_m[(v * d.width + u) as usize];
            if z.is_finite() {
                heat(1.0 - (z - lo) / span)
            } else {
                Color::Black
            }
        };
        for cy in 0..area.height {
            for cx in 0..area.width {
                if let Some(cell) = buf.cell_mut((area.x + cx, area.y + cy)) {
                    cell.set_symbol("▀")
                        .set_fg(px(cx, cy as u32 * 2))
                        .set_bg(px(cx, cy as u32 * 2 + 1));
                }
            }
        }
    }
}

/// The 12 edges of each gripper box at a grasp, in the world.
pub fn gripper_edges(position: [f64; 3], xyzw: [f64; 4], width: f64) -> Vec<([f32; 3], [f32; 3])> {
    let mut edges = Vec::new();
    for b in Gripper::default().world_boxes(position, xyzw, width) {
        for i in 0..8usize {
            for bit in [1usize, 2, 4] {
                if i & bit == 0 {
                    edges.push((b.corner(i), b.corner(i | bit)));
                }
            }
        }
    }
    edges
}

/// What the two views of an attempt draw: the segment with its fitness, the scene around it, the
/// robot's points, the gripper's and the workspace's edges.
struct Scene3d<'a> {
    points: &'a [[f32; 3]],
    fitness: &'a [f32],
    scene: &'a [[f32; 3]],
    robot: &'a [[f32; 3]],
    edges: Vec<([f32; 3], [f32; 3])>,
    box_edges: Vec<([f32; 3], [f32; 3])>,
}

/// One projection of the classified segment (coloured by fitness), the gripper's outline, in
/// grey the scene points around the segment (the view is framed on the segment, so its
/// neighbours show where segmentation cut), in magenta the points taken out as the robot's and
/// in yellow the workspace box's edges.
fn projection(
    title: &str,
    view: &Scene3d,
    axes: (usize, usize),
) -> Canvas<'static, impl Fn(&mut ratatui::widgets::canvas::Context<'_>)> {
    let (points, fitness, scene, robot) = (view.points, view.fitness, view.scene, view.robot);
    let (edges, box_edges) = (&view.edges[..], &view.box_edges[..]);
    let (a, b) = axes;
    let all: Vec<[f32; 3]> = points
        .iter()
        .copied()
        .chain(edges.iter().flat_map(|e| [e.0, e.1]))
        .collect();
    let (mut lo_a, mut hi_a, mut lo_b, mut hi_b) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &all {
        lo_a = lo_a.min(p[a] as f64);
        hi_a = hi_a.max(p[a] as f64);
        lo_b = lo_b.min(p[b] as f64);
        hi_b = hi_b.max(p[b] as f64);
    }
    if all.is_empty() {
        (lo_a, hi_a, lo_b, hi_b) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = ((hi_a - lo_a).max(hi_b - lo_b) * 0.1).max(0.03);
    let inside = |p: &[f32; 3]| {
        let (x, y) = (p[a] as f64, p[b] as f64);
        x >= lo_a - pad && x <= hi_a + pad && y >= lo_b - pad && y <= hi_b + pad
    };
    let around: Vec<(f64, f64)> = scene
        .iter()
        .filter(|p| inside(p))
        .map(|p| (p[a] as f64, p[b] as f64))
        .collect();
    let buckets: Vec<Vec<(f64, f64)>> = (0..5)
        .map(|k| {
            points
                .iter()
                .zip(fitness)
                .filter(|(_, f)| ((**f * 5.0).floor() as usize).min(4) == k)
                .map(|(p, _)| (p[a] as f64, p[b] as f64))
                .collect()
        })
        .collect();
    let near_robot: Vec<(f64, f64)> = robot
        .iter()
        .filter(|p| inside(p))
        .map(|p| (p[a] as f64, p[b] as f64))
        .collect();
    let flat = |e: &[([f32; 3], [f32; 3])]| -> Vec<(f64, f64, f64, f64)> {
        e.iter()
            .map(|(p, q)| (p[a] as f64, p[b] as f64, q[a] as f64, q[b] as f64))
            .collect()
    };
    let lines = flat(edges);
    let box_lines = flat(box_edges);
    let names = ["x", "y", "z"];
    Canvas::default()
        .block(Block::bordered().title(format!("{title} ({}-{})", names[a], names[b])))
        .marker(Marker::Braille)
        .x_bounds([lo_a - pad, hi_a + pad])
        .y_bounds([lo_b - pad, hi_b + pad])
        .paint(move |ctx| {
            for (x1, y1, x2, y2) in &box_lines {
                ctx.draw(&CLine {
                    x1: *x1,
                    y1: *y1,
                    x2: *x2,
                    y2: *y2,
                    color: Color::Yellow,
                });
            }
            ctx.draw(&Points {
                coords: &around,
                color: Color::DarkGray,
            });
            ctx.draw(&Points {
                coords: &near_robot,
                color: Color::Magenta,
            });
            for (k, pts) in buckets.iter().enumerate() {
                let [r, g, b] = crate::grasp::fitness_colour((k as f32 + 0.5) / 5.0);
                ctx.draw(&Points {
                    coords: pts,
                    color: Color::Rgb(r, g, b),
                });
            }
            for (x1, y1, x2, y2) in &lines {
                ctx.draw(&CLine {
                    x1: *x1,
                    y1: *y1,
                    x2: *x2,
                    y2: *y2,
                    color: Color::White,
                });
            }
        })
}

fn draw_attempt(f: &mut Frame, app: &App, area: Rect) {
    let Some(r) = app.current() else {
        f.render_widget(
            Paragraph::new("no attempt selected (the filter hides every attempt)")
                .block(Block::bordered()),
            area,
        );
        return;
    };
    let a = app.attempt(r);
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(area);
    let [depth_area, trace_area] =
        Layout::vertical([Constraint::Percentage(60), Constraint::Percentage(40)]).areas(left);
    let [views, numbers] =
        Layout::vertical([Constraint::Percentage(55), Constraint::Percentage(45)]).areas(right);
    let [top_area, side_area] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(views);
    draw_depth(f, app, r, depth_area);
    draw_gripper_trace(f, a, trace_area);
    draw_views(f, app.prediction(r), top_area, side_area);
    f.render_widget(
        Paragraph::new(attempt_numbers(app, r))
            .block(Block::bordered().title("Numbers"))
            .wrap(Wrap { trim: true }),
        numbers,
    );
}

/// The attempt's depth frame (loading, or why it cannot be shown).
fn draw_depth(f: &mut Frame, app: &App, r: RowRef, area: Rect) {
    let a = app.attempt(r);
    let block = Block::bordered().title(format!("Depth {} #{}", file_name(app, r), a.attempt));
    let inner = block.inner(area);
    f.render_widget(block, area);
    match app.depth.as_ref().filter(|(at, _)| *at == r) {
        Some((_, Ok(d))) => {
            let marks = app.prediction(r).and_then(|p| {
                Some(depth_marks(
                    a.intrinsics.as_ref()?,
                    a.camera_pose.as_ref()?,
                    p,
                ))
            });
            f.render_widget(
                DepthFrame {
                    depth: d,
                    marks: marks.as_ref(),
                },
                inner,
            )
        }
        Some((_, Err(e))) => {
            f.render_widget(Paragraph::new(e.clone()).wrap(Wrap { trim: true }), inner)
        }
        None => f.render_widget(Paragraph::new("loading..."), inner),
    }
}

/// The gripper's opening over the attempt, the grasp time marked.
fn draw_gripper_trace(f: &mut Frame, a: &Attempt, area: Rect) {
    let t0 = a.start_ns;
    let trace: Vec<(f64, f64)> = a
        .gripper_trace
        .iter()
        .map(|(t, w)| ((t - t0) as f64 / 1e9, *w * 1000.0))
        .collect();
    let t_end = ((a.end_ns - t0) as f64 / 1e9).max(0.1);
    let w_max = trace.iter().map(|p| p.1).fold(10.0, f64::max) * 1.1;
    let grasp_line: Vec<(f64, f64)> = a
        .grasp_ns
        .map(|g| (g - t0) as f64 / 1e9)
        .map(|t| vec![(t, 0.0), (t, w_max)])
        .unwrap_or_default();
    let datasets = vec![
        Dataset::default()
            .name("width (mm)")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::new().fg(Color::Cyan))
            .data(&trace),
        Dataset::default()
            .name("grasp")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(Style::new().fg(Color::Yellow))
            .data(&grasp_line),
    ];
    let chart = Chart::new(datasets)
        .block(Block::bordered().title("Gripper opening"))
        .x_axis(
            Axis::default()
                .title("s")
                .bounds([0.0, t_end])
                .labels(["0".to_string(), format!("{t_end:.1}")]),
        )
        .y_axis(
            Axis::default()
                .title("mm")
                .bounds([0.0, w_max])
                .labels(["0".to_string(), format!("{w_max:.0}")]),
        );
    f.render_widget(chart, area);
}

/// The predicted cloud (fitness as colour, the scene around it grey) and the chosen grasp's
/// outline, from above and from the side.
fn draw_views(f: &mut Frame, pred: Option<&AttemptReplay>, top_area: Rect, side_area: Rect) {
    let (points, fitness, scene): (&[[f32; 3]], &[f32], &[[f32; 3]]) =
        pred.map_or((&[], &[], &[]), |p| (&p.points, &p.fitness, &p.scene));
    let robot: &[[f32; 3]] = pred.map_or(&[], |p| &p.robot);
    let box_edges = pred
        .and_then(|p| p.workspace.as_ref())
        .map(workspace_edges)
        .unwrap_or_default();
    let edges = pred
        .and_then(|p| p.grasp.as_ref())
        .map(|g| gripper_edges(g.position, g.orientation_xyzw, g.width))
        .unwrap_or_default();
    let view = Scene3d {
        points,
        fitness,
        scene,
        robot,
        edges,
        box_edges,
    };
    f.render_widget(projection("Top", &view, (0, 1)), top_area);
    f.render_widget(projection("Side", &view, (0, 2)), side_area);
}

/// The attempt's numbers: scenario, classes, outcomes, the prediction and its grasp, the
/// executed grasp, joints and the note.
fn attempt_numbers(app: &App, r: RowRef) -> Vec<Line<'static>> {
    let a = app.attempt(r);
    let pred = app.prediction(r);
    let label = app.label(r);
    let mut lines = vec![
        Line::from(format!(
            "scenario {}   true class {}",
            a.scenario.as_deref().unwrap_or("-"),
            app.true_class(r).unwrap_or_else(|| "-".into())
        )),
        Line::from(format!(
            "recorded {}   label {}   suggested {}",
            if a.in_progress {
                "in progress (still being recorded)".to_string()
            } else {
                a.outcome.map_or("-".into(), |o| o.to_string())
            },
            label.verdict.map_or("-", |v| v.name()),
            app.suggestion(r).map_or("-", |v| v.name())
        )),
    ];
    match pred {
        Some(p) => {
            let votes: Vec<String> = p
                .votes
                .iter()
                .filter(|(_, n)| *n > 0)
                .map(|(c, n)| format!("{c} {n}"))
                .collect();
            lines.push(Line::from(format!(
                "predicted {}   votes {}   {:.0} ms",
                p.predicted_class.as_deref().unwrap_or("-"),
                votes.join(", "),
                p.ms
            )));
            if p.scene_points > 0 {
                lines.push(Line::from(format!(
                    "segment {} of {} points, {} segments (rest grey)",
                    p.segment_points, p.scene_points, p.segments
                )));
            }
            if !p.robot.is_empty() {
                lines.push(Line::from(format!(
                    "robot: {} points taken out (magenta)",
                    p.robot.len()
                )));
            }
            if let Some(w) = &p.workspace {
                lines.push(Line::from(format!(
                    "workspace (yellow) x {:.2}..{:.2} y {:.2}..{:.2} z {:.2}..{:.2} m",
                    w.min[0], w.max[0], w.min[1], w.max[1], w.min[2], w.max[2]
                )));
            }
            if let Some(w) = &p.warning {
                lines.push(Line::styled(
                    format!("warning: {w}"),
                    Style::new().fg(Color::Yellow),
                ));
            }
            match &p.grasp {
                Some(g) => {
                    lines.push(Line::from(format!(
                        "quality {:.2}   width {:.1} mm   rank {}",
                        g.quality,
                        g.width * 1000.0,
                        g.fallback_rank
                    )));
                    lines.push(Line::from(format!(
                        "pose {} ({:.3}, {:.3}, {:.3}) m",
                        g.frame, g.position[0], g.position[1], g.position[2]
                    )));
                    let q = g.orientation_xyzw;
                    lines.push(Line::from(format!(
                        "quat xyzw ({:.3}, {:.3}, {:.3}, {:.3})",
                        q[0], q[1], q[2], q[3]
                    )));
                    let c = g.position_camera;
                    lines.push(Line::from(format!(
                        "camera frame ({:.3}, {:.3}, {:.3}) m",
                        c[0], c[1], c[2]
                    )));
                }
                None => lines.push(Line::from(format!(
                    "no grasp: {}",
                    p.problem.as_deref().unwrap_or("-")
                ))),
            }
        }
        None => lines.push(Line::from("prediction pending...")),
    }
    if let Some(g) = &a.executed_grasp {
        lines.push(Line::from(format!(
            "executed ({:.3}, {:.3}, {:.3}) width {:.1} mm",
            g.position[0],
            g.position[1],
            g.position[2],
            g.width * 1000.0
        )));
    }
    if !a.joints_at_grasp.is_empty() {
        let j: Vec<String> = a
            .joints_at_grasp
            .iter()
            .take(4)
            .map(|(n, v)| format!("{n} {v:.3}"))
            .collect();
        lines.push(Line::from(format!("joints {}", j.join(", "))));
    }
    if let Some(n) = &label.note {
        lines.push(Line::from(format!("note: {n}")));
    }
    lines
}

fn draw_stats(f: &mut Frame, app: &App, area: Rect) {
    let s = app.summary();
    let [left, right] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(area);
    let [left, sources_area] =
        Layout::vertical([Constraint::Min(0), Constraint::Length(2)]).areas(left);
    let mut rows: Vec<Row> = Vec::new();
    let rate_row = |name: String, r: &Rate, style: Style| {
        Row::new(vec![
            name,
            r.attempts.to_string(),
            r.successes.to_string(),
            pct(r),
        ])
        .style(style)
    };
    for (c, r) in &s.per_class {
        rows.push(rate_row(c.clone(), r, Style::new()));
    }
    for (sc, r) in &s.per_scenario {
        rows.push(rate_row(format!("scenario {sc}"), r, Style::new().italic()));
    }
    rows.push(rate_row("overall".into(), &s.overall, Style::new().bold()));
    let sources: Vec<String> = s
        .outcomes_by_source
        .iter()
        .map(|(k, v)| format!("{v} {k}"))
        .collect();
    let title = "Grasp success, 95% Wilson interval".to_string();
    let outcome_sources = format!(
        "outcomes: {}; {} without outcome (unlabelled and not recorded, or skipped)",
        if sources.is_empty() {
            "none".to_string()
        } else {
            sources.join(", ")
        },
        s.without_outcome
    );
    f.render_widget(
        Paragraph::new(outcome_sources).wrap(Wrap { trim: true }),
        sources_area,
    );
    let widths = [
        Constraint::Min(20),
        Constraint::Length(5),
        Constraint::Length(5),
        Constraint::Length(22),
    ];
    f.render_widget(
        Table::new(rows, widths)
            .header(Row::new(["class", "n", "ok", "rate [95% CI]"]).style(Style::new().bold()))
            .block(Block::bordered().title(title)),
        left,
    );
    let c = &s.confusion;
    let used: Vec<usize> = (0..c.classes.len())
        .filter(|i| c.counts[*i].iter().sum::<u32>() > 0 || c.counts.iter().any(|row| row[*i] > 0))
        .collect();
    let short = |n: &str| n.chars().take(5).collect::<String>();
    let mut header = vec![Cell::from("true \\ pred")];
    header.extend(used.iter().map(|i| Cell::from(short(&c.classes[*i]))));
    let rows: Vec<Row> = used
        .iter()
        .map(|t| {
            let mut cells = vec![Cell::from(c.classes[*t].clone())];
            cells.extend(used.iter().map(|p| {
                let n = c.counts[*t][*p];
                let style = if n == 0 {
                    Style::new().dim()
                } else if t == p {
                    Style::new().fg(Color::Green)
                } else {
                    Style::new().fg(Color::Red)
                };
                Cell::from(n.to_string()).style(style)
            }));
            Row::new(cells)
        })
        .collect();
    let mut widths = vec![Constraint::Length(20)];
    widths.extend(used.iter().map(|_| Constraint::Length(6)));
    let title = format!(
        "Confusion (predicted vs true): accuracy {} of {} {}",
        c.correct,
        c.total,
        pct(&c.accuracy)
    );
    f.render_widget(
        Table::new(rows, widths)
            .header(Row::new(header).style(Style::new().bold()))
            .block(Block::bordered().title(title)),
        right,
    );
}

fn centred(area: Rect, w: u16, h: u16) -> Rect {
    let w = w.min(area.width);
    let h = h.min(area.height);
    Rect {
        x: area.x + (area.width - w) / 2,
        y: area.y + (area.height - h) / 2,
        width: w,
        height: h,
    }
}

fn draw_help(f: &mut Frame) {
    let area = centred(f.area(), 70, BINDINGS.len() as u16 + 2);
    let lines: Vec<Line> = BINDINGS
        .iter()
        .map(|(k, what)| {
            Line::from(vec![
                Span::styled(format!("{k:>14}  "), Style::new().bold()),
                Span::raw(*what),
            ])
        })
        .collect();
    f.render_widget(Clear, area);
    f.render_widget(
        Paragraph::new(lines).block(Block::bordered().title("Keys (Esc or ? closes)")),
        area,
    );
}

fn draw_class_picker(f: &mut Frame, app: &App, selected: usize) {
    let classes = app.all_classes();
    let area = centred(f.area(), 36, classes.len() as u16 + 2);
    let lines: Vec<Line> = classes
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let l = Line::from(format!("{} {c}", i + 1));
            if i == selected {
                l.style(Style::new().reversed())
            } else {
                l
            }
        })
        .collect();
    f.render_widget(Clear, area);
    f.render_widget(
        Paragraph::new(lines).block(Block::bordered().title("True class")),
        area,
    );
}

fn draw_note(f: &mut Frame, text: &str) {
    let area = centred(f.area(), 60, 3);
    f.render_widget(Clear, area);
    f.render_widget(
        Paragraph::new(format!("{text}_"))
            .alignment(Alignment::Left)
            .block(Block::bordered().title("Note (Enter saves, Esc cancels)"))
            .style(Style::new().add_modifier(Modifier::BOLD)),
        area,
    );
}
