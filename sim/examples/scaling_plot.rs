//! Draws `docs/scaling.png` and prints the scaling table from the results
//! of `cargo bench -p topoq-server --bench scaling` (criterion's
//! `target/criterion/scaling_*/*/new/estimates.json`), so the plot is
//! redrawn from whatever the last benchmark run measured:
//!
//! ```text
//! cargo bench -p topoq-server --bench scaling
//! cargo run --release -p topoq-sim --example scaling_plot [target/criterion] [docs/scaling.png]
//! ```
//!
//! Each panel is log-log with a grey reference curve of the form we
//! expect, a fixed cost plus one linear in N (or M), through the smallest
//! and the largest measured point (the largest 2-D field for M): a pure slope 1 through the smallest
//! would ignore the field's fixed cost, which dominates at small N.

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontStyle;

/// Median in microseconds of one criterion benchmark.
fn median_us(dir: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(dir.join("new/estimates.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    Some(v["median"]["point_estimate"].as_f64()? / 1000.0)
}

struct Panel {
    title: &'static str,
    x_label: &'static str,
    /// (x, label, median us)
    points: Vec<(f64, String, f64)>,
    slope_label: &'static str,
    /// The reference is fitted through the first and the `fit`-th point
    /// (the 3-D field is another regime: its own kernel and constants).
    fit: usize,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let root = PathBuf::from(args.next().unwrap_or_else(|| "target/criterion".into()));
    let out = PathBuf::from(args.next().unwrap_or_else(|| "docs/scaling.png".into()));
    let neurons: Vec<(f64, String, f64)> = [16, 64, 256, 1024]
        .iter()
        .filter_map(|n| {
            median_us(&root.join(format!("scaling_neurons/{n}")))
                .map(|t| (*n as f64, format!("N = {n}"), t))
        })
        .collect();
    let fields: Vec<(f64, String, f64)> = [
        ("11x11", 121.0),
        ("21x21", 441.0),
        ("41x41", 1681.0),
        ("15x15x15", 3375.0),
    ]
    .iter()
    .filter_map(|(name, m)| {
        median_us(&root.join(format!("scaling_field/{name}")))
            .map(|t| (*m, format!("{name} (M = {m})"), t))
    })
    .collect();
    if neurons.is_empty() && fields.is_empty() {
        return Err(format!(
            "no results under {}: run `cargo bench -p topoq-server --bench scaling` first",
            root.display()
        )
        .into());
    }
    // The README's table is laid out from these lines.
    println!("| benchmark | median per decide+learn |");
    println!("| --- | --- |");
    for (_, label, t) in neurons.iter().chain(&fields) {
        println!("| {label} | {t:.1} us |");
    }
    let panels = [
        Panel {
            title: "state map size (21 x 21 field)",
            x_label: "neurons N",
            points: neurons,
            slope_label: "a + b N: the field, plus the state map's O(N D)",
            fit: usize::MAX,
        },
        Panel {
            title: "field size (N = 128)",
            x_label: "cells M",
            points: fields,
            slope_label: "a + b M through the 2-D fields: O(M d R) per iteration",
            fit: 3,
        },
    ];
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "the embedded font did not load")?;
    let area = BitMapBackend::new(&out, (1200, 520)).into_drawing_area();
    area.fill(&WHITE)?;
    for (panel, area) in panels.iter().zip(area.split_evenly((1, 2))) {
        if panel.points.is_empty() {
            continue;
        }
        let xs = panel.points.iter().map(|p| p.0);
        let ts = panel.points.iter().map(|p| p.2);
        let (x0, x1) = (xs.clone().fold(f64::MAX, f64::min), xs.fold(0.0, f64::max));
        let (t0, t1) = (ts.clone().fold(f64::MAX, f64::min), ts.fold(0.0, f64::max));
        let mut chart = ChartBuilder::on(&area)
            .caption(panel.title, ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(65)
            .build_cartesian_2d(
                (x0 / 1.5..x1 * 1.5).log_scale(),
                (t0 / 3.0..t1 * 3.0).log_scale(),
            )?;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc("median per decide+learn (us)")
            .x_labels(5)
            .y_labels(6)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.0}"))
            .label_style(("sans-serif", 14))
            .draw()?;
        let last = panel.fit.min(panel.points.len()) - 1;
        let (first, last) = (&panel.points[0], &panel.points[last]);
        let b = if last.0 > first.0 {
            (last.2 - first.2) / (last.0 - first.0)
        } else {
            0.0
        };
        let a = first.2 - b * first.0;
        let reference = |x: f64| a + b * x;
        // A curve on log-log axes: drawn through many points.
        let xs = (0..=64).map(|i| x0 * (x1 / x0).powf(f64::from(i) / 64.0));
        chart
            .draw_series(LineSeries::new(
                xs.map(|x| (x, reference(x))).filter(|p| p.1 > 0.0),
                ShapeStyle::from(&RGBColor(150, 150, 150)).stroke_width(2),
            ))?
            .label(panel.slope_label)
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], RGBColor(150, 150, 150)));
        let blue = RGBColor(30, 80, 220);
        chart
            .draw_series(LineSeries::new(
                panel.points.iter().map(|p| (p.0, p.2)),
                blue.stroke_width(2),
            ))?
            .label("measured")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], blue));
        chart.draw_series(
            panel
                .points
                .iter()
                .map(|p| Circle::new((p.0, p.2), 4, blue.filled())),
        )?;
        let last = panel.points.len() - 1;
        chart.draw_series(panel.points.iter().enumerate().map(|(i, p)| {
            // The last label ends at its point, so that it stays inside.
            let h = if i == last { HPos::Right } else { HPos::Left };
            let style =
                TextStyle::from(("sans-serif", 13).into_font()).pos(Pos::new(h, VPos::Bottom));
            Text::new(format!("{}: {:.0} us", p.1, p.2), (p.0, p.2 * 1.15), style)
        }))?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    area.present()?;
    println!("wrote {}", out.display());
    Ok(())
}
