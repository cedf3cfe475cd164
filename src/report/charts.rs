//! The report's charts as SVG text, drawn with `plotters`: per-class rates as grouped bars with
//! 95% Wilson whiskers and one dashed line per series at its overall rate, and confusion matrices
//! as heat maps with the count in each cell. Pure: figures in, SVG out.

use std::collections::BTreeMap;

use plotters::{
    coord::{Shift, types::RangedCoordf64},
    prelude::*,
    style::text_anchor::{HPos, Pos, VPos},
};

use super::ReportError;
use crate::{labels::summary::Confusion, stats::Rate};

/// One series of a bar chart: a rate per class and its overall rate.
pub struct Series<'a> {
    pub name: &'a str,
    pub per_class: &'a BTreeMap<String, Rate>,
    pub overall: Rate,
}

/// Series colours (colour-blind safe, Okabe-Ito).
const COLOURS: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
];

fn err(e: impl std::fmt::Display) -> ReportError {
    ReportError::Chart(e.to_string())
}

type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Writes category names under (or, `vertical`, left of) the slot centres `0.5, 1.5, ...` of a
/// categorical axis (rows counted from the top); plotters' own tick labels sit at round numbers.
fn slot_labels(
    root: &DrawingArea<SVGBackend, Shift>,
    chart: &Chart,
    names: &[String],
    vertical: bool,
) -> Result<(), ReportError> {
    let n = names.len();
    for (i, name) in names.iter().enumerate() {
        let centre = i as f64 + 0.5;
        let font = ("sans-serif", 14).into_font();
        let (style, at) = if vertical {
            let (x, y) = chart.backend_coord(&(0.0, n as f64 - centre));
            (
                font.into_text_style(root)
                    .pos(Pos::new(HPos::Right, VPos::Center)),
                (x - 6, y),
            )
        } else {
            let (x, y) = chart.backend_coord(&(centre, chart.y_range().start));
            (
                font.into_text_style(root)
                    .pos(Pos::new(HPos::Center, VPos::Top)),
                (x, y + 6),
            )
        };
        root.draw(&Text::new(name.clone(), at, style))
            .map_err(err)?;
    }
    Ok(())
}

/// Grouped bars per class, whiskers at the Wilson interval, a dashed line per series at its
/// overall rate. Classes without attempts in a series get no bar.
pub fn rate_bars(
    title: &str,
    y_label: &str,
    classes: &[String],
    series: &[Series],
) -> Result<String, ReportError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..classes.len().max(1) as f64, 0f64..1.05f64)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_label_formatter(&|y| format!("{:.0}%", y * 100.0))
            .y_desc(y_label)
            .draw()
            .map_err(err)?;
        slot_labels(&root, &chart, classes, false)?;
        let m = series.len().max(1) as f64;
        let w = 0.8 / m;
        for (j, s) in series.iter().enumerate() {
            let colour = COLOURS[j % COLOURS.len()];
            let mut bars = Vec::new();
            let mut whiskers = Vec::new();
            for (i, c) in classes.iter().enumerate() {
                let Some(r) = s.per_class.get(c) else {
                    continue;
                };
                let (Some(v), Some(lo), Some(hi)) = (r.rate, r.low, r.high) else {
                    continue;
                };
                let x0 = i as f64 + 0.1 + j as f64 * w;
                bars.push(Rectangle::new(
                    [(x0, 0.0), (x0 + w * 0.9, v)],
                    colour.mix(0.75).filled(),
                ));
                whiskers.push(ErrorBar::new_vertical(
                    x0 + w * 0.45,
                    lo,
                    v,
                    hi,
                    BLACK.stroke_width(1),
                    6,
                ));
            }
            chart.draw_series(bars).map_err(err)?;
            chart.draw_series(whiskers).map_err(err)?;
            let Some(avg) = s.overall.rate else {
                // Still named in the legend, so a series with nothing to show is not missed.
                chart
                    .draw_series(LineSeries::new(std::iter::empty::<(f64, f64)>(), colour))
                    .map_err(err)?
                    .label(format!("{} (no attempts)", s.name))
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                    });
                continue;
            };
            {
                let n = classes.len().max(1) as f64;
                let name = format!(
                    "{} (overall {:.0}%, n = {})",
                    s.name,
                    avg * 100.0,
                    s.overall.attempts
                );
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, avg), (n, avg)],
                        8,
                        5,
                        colour.stroke_width(2),
                    ))
                    .map_err(err)?
                    .label(name)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                    });
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

/// The confusion matrix as a heat map: rows are true classes, columns predicted ones, each cell
/// shaded by its share of the row and labelled with its count.
pub fn confusion(title: &str, c: &Confusion) -> Result<String, ReportError> {
    let n = c.classes.len();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (620, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(110)
            .build_cartesian_2d(0f64..n.max(1) as f64, 0f64..n.max(1) as f64)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(0)
            .y_labels(0)
            .x_desc("predicted")
            .y_desc("true")
            .draw()
            .map_err(err)?;
        // Row i (true class i) is drawn from the top.
        slot_labels(&root, &chart, &c.classes, false)?;
        slot_labels(&root, &chart, &c.classes, true)?;
        let mut cells = Vec::new();
        let mut labels = Vec::new();
        for (t, row) in c.counts.iter().enumerate() {
            let total: u32 = row.iter().sum();
            for (p, &k) in row.iter().enumerate() {
                let share = if total > 0 {
                    k as f64 / total as f64
                } else {
                    0.0
                };
                let y = (n - 1 - t) as f64;
                let shade = RGBColor(
                    (255.0 - share * 255.0) as u8,
                    (255.0 - share * 141.0) as u8,
                    (255.0 - share * 77.0) as u8,
                );
                cells.push(Rectangle::new(
                    [(p as f64, y), (p as f64 + 1.0, y + 1.0)],
                    shade.filled(),
                ));
                if k > 0 {
                    let ink = if share > 0.5 { WHITE } else { BLACK };
                    labels.push(Text::new(
                        k.to_string(),
                        (p as f64 + 0.42, y + 0.6),
                        ("sans-serif", 16).into_font().color(&ink),
                    ));
                }
            }
        }
        chart.draw_series(cells).map_err(err)?;
        chart.draw_series(labels).map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The text of every `<text>` element.
    fn texts(svg: &str) -> Vec<String> {
        svg.split("<text")
            .skip(1)
            .map(|t| {
                t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()]
                    .trim()
                    .to_string()
            })
            .collect()
    }

    #[test]
    fn bars_draw_one_bar_and_whisker_per_class_with_attempts() {
        let classes: Vec<String> = ["box", "mug", "sphere"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let per_class: BTreeMap<String, Rate> = [
            ("box".to_string(), Rate::of(3, 4)),
            ("mug".to_string(), Rate::of(0, 2)),
        ]
        .into();
        let svg = rate_bars(
            "t",
            "success",
            &classes,
            &[Series {
                name: "executed",
                per_class: &per_class,
                overall: Rate::of(3, 6),
            }],
        )
        .unwrap();
        assert!(svg.starts_with("<svg"), "{}", &svg[..60.min(svg.len())]);
        let t = texts(&svg);
        assert!(
            t.contains(&"executed (overall 50%, n = 6)".to_string()),
            "{t:?}"
        );
        for c in &classes {
            assert!(t.contains(c), "no label {c} in {t:?}");
        }
        // The 0% bar is a zero-height rectangle; both bars are drawn in the series colour.
        assert_eq!(
            svg.matches("opacity=\"0.75\" fill=\"#0072B2\"").count(),
            2,
            "{svg}"
        );
    }

    #[test]
    fn heat_map_labels_every_nonzero_cell() {
        let c = Confusion {
            classes: vec!["a".into(), "b".into()],
            counts: vec![vec![5, 1], vec![0, 7]],
            correct: 12,
            total: 13,
            accuracy: Rate::of(12, 13),
        };
        let t = texts(&confusion("c", &c).unwrap());
        for k in ["5", "1", "7", "a", "b", "predicted", "true"] {
            assert!(t.contains(&k.to_string()), "missing {k} in {t:?}");
        }
        assert!(!t.contains(&"0".to_string()), "{t:?}");
    }
}
