//! Labelled charts: learning curves (the paper's Fig. 8) and the
//! after-learning comparison (Fig. 9). Text is drawn with DejaVu Sans,
//! embedded in the binary, so charts look the same on a machine without
//! any system fonts.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;

use crate::config::SimConfig;
use crate::plot::{bitmap_area, draw_top_view, present, top_view_size, PlotError, TopViewEpisode};

fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("plot error: {e:?}"))
}

/// Registers the embedded font once per process.
pub(crate) fn fonts() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the embedded DejaVu Sans font did not load".to_string())
    })
    .clone()
    .map_err(PlotError)
}

/// A named line with its colour.
pub struct Series<'a> {
    pub name: &'a str,
    pub colour: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// One panel of a line chart.
pub struct Panel<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub y_range: (f64, f64),
    pub series: Vec<Series<'a>>,
}

/// Colours per method, the same in every chart.
pub fn method_colour(method: &str) -> RGBColor {
    match method {
        "nfq" | "1 robot" => RGBColor(30, 80, 220),
        "discrete" => RGBColor(230, 120, 20),
        "random" => RGBColor(120, 120, 120),
        "nfq + teacher" | "2 robots" => RGBColor(40, 160, 60),
        "4 robots" => RGBColor(170, 40, 160),
        _ => RGBColor(40, 160, 60),
    }
}

/// Side-by-side line panels in one PNG, each with axes, labels and a legend.
pub fn save_line_panels(path: &Path, panels: &[Panel], size: (u32, u32)) -> Result<(), PlotError> {
    fonts()?;
    let root = bitmap_area(path, size)?;
    draw_line_panels(&root, panels)?;
    present(&root, path)
}

/// [`save_line_panels`] onto any drawing area (a test draws into memory).
fn draw_line_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    panels: &[Panel],
) -> Result<(), PlotError> {
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(areas) {
        let x_max = panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .fold(1.0f64, f64::max);
        let mut chart = ChartBuilder::on(&area)
            .caption(panel.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..x_max, panel.y_range.0..panel.y_range.1)
            .map_err(err)?;
        // The x axis counts trials: on a short run the default ten ticks
        // would fall between whole trials and print the same label twice.
        let x_ticks = (x_max.ceil() as usize + 1).min(11);
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .x_labels(x_ticks)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.2}"))
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for s in &panel.series {
            let colour = s.colour;
            chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied(),
                    colour.stroke_width(2),
                ))
                .map_err(err)?
                .label(s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
            // A line through one point draws nothing: a one-trial run
            // shows its point.
            if let [only] = s.points.as_slice() {
                chart
                    .draw_series(std::iter::once(Circle::new(*only, 4, colour.filled())))
                    .map_err(err)?;
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
    }
    Ok(())
}

/// Grouped bars: for each group (a start), one bar per method.
pub struct BarPanel<'a> {
    pub title: &'a str,
    pub y_label: &'a str,
    pub y_max: f64,
    pub groups: Vec<&'a str>,
    /// (method, value per group)
    pub bars: Vec<(&'a str, Vec<f64>)>,
}

/// Side-by-side grouped bar panels in one PNG (the paper's Fig. 9).
pub fn save_bar_panels(
    path: &Path,
    panels: &[BarPanel],
    size: (u32, u32),
) -> Result<(), PlotError> {
    fonts()?;
    let root = bitmap_area(path, size)?;
    root.fill(&WHITE).map_err(err)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(areas) {
        let groups = panel.groups.len();
        let per = panel.bars.len().max(1) as f64;
        let mut chart = ChartBuilder::on(&area)
            .caption(panel.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..groups as f64, 0.0..panel.y_max)
            .map_err(err)?;
        let names = panel.groups.clone();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(groups * 2 + 1)
            .x_label_formatter(&move |x| {
                let i = x.floor() as usize;
                if (x - i as f64 - 0.5).abs() < 0.01 && i < names.len() {
                    names[i].to_string()
                } else {
                    String::new()
                }
            })
            .x_desc("start")
            .y_desc(panel.y_label)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(err)?;
        for (m, (method, values)) in panel.bars.iter().enumerate() {
            let colour = method_colour(method);
            let width = 0.8 / per;
            chart
                .draw_series(values.iter().enumerate().map(|(g, v)| {
                    let x0 = g as f64 + 0.1 + m as f64 * width;
                    Rectangle::new([(x0, 0.0), (x0 + width * 0.9, *v)], colour.filled())
                }))
                .map_err(err)?
                .label(*method)
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
    }
    present(&root, path)
}

/// Top views of the arena in a `rows` x `cols` grid in one PNG, each under
/// its title (the paper's Fig. 7 layout), at 8 pixels per cm.
pub fn save_top_view_grid(
    path: &Path,
    sim: &SimConfig,
    (rows, cols): (usize, usize),
    panels: &[(String, Vec<TopViewEpisode>)],
) -> Result<(), PlotError> {
    fonts()?;
    let px = 8;
    let (w, h) = top_view_size(sim, px);
    let title_h = 28;
    // Saturating: a huge arena then fails the size check, not an overflow.
    let size = (
        (cols as u32).saturating_mul(w),
        (rows as u32).saturating_mul(h.saturating_add(title_h)),
    );
    let root = bitmap_area(path, size)?;
    root.fill(&WHITE).map_err(err)?;
    for (area, (title, episodes)) in root.split_evenly((rows, cols)).into_iter().zip(panels) {
        let (top, view) = area.split_vertically(title_h);
        top.draw_text(title, &("sans-serif", 18).into_font().color(&BLACK), (8, 5))
            .map_err(err)?;
        draw_top_view(&view, sim, episodes, px)?;
    }
    present(&root, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Pixels of `colour` in a 600 x 300 chart of one series.
    fn painted(points: Vec<(f64, f64)>, colour: RGBColor) -> usize {
        fonts().unwrap();
        let (w, h) = (600u32, 300u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let panel = Panel {
                title: "t",
                x_label: "trial",
                y_label: "rate",
                y_range: (0.0, 1.0),
                series: vec![Series {
                    name: "nfq",
                    colour,
                    points,
                }],
            };
            draw_line_panels(&root, &[panel]).unwrap();
            root.present().unwrap();
        }
        buf.chunks(3)
            .filter(|p| p == &[colour.0, colour.1, colour.2])
            .count()
    }

    #[test]
    fn a_one_trial_curve_shows_its_point() {
        let colour = method_colour("nfq");
        // The legend's swatch alone, then with the one point drawn.
        let legend = painted(Vec::new(), colour);
        let point = painted(vec![(1.0, 0.5)], colour);
        assert!(
            point >= legend + 30,
            "legend {legend}, with the point {point}"
        );
    }
}
