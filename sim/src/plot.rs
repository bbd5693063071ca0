//! PNG output: the camera view with its fits, and the top view of the arena
//! with trajectories (the paper's Fig. 7).
//!
//! Drawn with plotters' bitmap backend and no text at all, so nothing
//! depends on system fonts; numbers go to stdout or JSON instead.

use std::path::Path;

use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::camera::RgbImage;
use crate::config::SimConfig;
use crate::geometry::Surface;
use crate::vision::Fits;
use crate::world::{Pose, StationPose, World};

/// A drawing failed (file or backend error); the message says which file
/// when it is about one.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(pub String);

fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("plot error: {e:?}"))
}

/// Largest upscaling factor of [`save_camera_png`]: 16 makes the default
/// 64x48 camera 1024x1024 with its bars; far more only asks the bitmap
/// backend for gigabytes.
pub const MAX_CAMERA_SCALE: u32 = 16;

/// Largest picture any PNG writer here draws, in pixels (a 10,000 x 6,400
/// image): a configuration with a huge arena gets an error, not an
/// allocation failure.
const MAX_PIXELS: u64 = 64_000_000;

/// A bitmap drawing area for `path` of `size` pixels, after checking that
/// the size is sane and that the file can be written, so that a missing
/// folder or a read-only file is reported with the path and the OS's
/// words (plotters' own error reaches us only after all the drawing, and
/// without the path).
pub(crate) fn bitmap_area(
    path: &Path,
    size: (u32, u32),
) -> Result<DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>, PlotError> {
    let pixels = size.0 as u64 * size.1 as u64;
    if pixels == 0 || pixels > MAX_PIXELS {
        return Err(PlotError(format!(
            "cannot draw {}: {} x {} pixels is outside 1 to {MAX_PIXELS} pixels",
            path.display(),
            size.0,
            size.1
        )));
    }
    // Opened without truncating: an old file stays as it was until the
    // picture replaces it.
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .map_err(|e| PlotError(format!("cannot write {}: {e}", path.display())))?;
    Ok(BitMapBackend::new(path, size).into_drawing_area())
}

/// Writes the finished picture to `path`, naming it if that fails.
pub(crate) fn present<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    path: &Path,
) -> Result<(), PlotError> {
    root.present()
        .map_err(|e| PlotError(format!("cannot write {}: {e}", path.display())))
}

/// Height of the fit bar strip under the camera image, in image rows.
const BAR_ROWS: usize = 16;

/// Saves the camera image upscaled `scale` times (nearest neighbour, 1 to
/// [`MAX_CAMERA_SCALE`]). If
/// `fits` is given, a strip of seven bars (b_l, b_c, b_r black; r_l, r_r
/// red; g_l, g_r green), heights proportional to the fit values, is added
/// below the image.
pub fn save_camera_png(
    image: &RgbImage,
    fits: Option<&Fits>,
    scale: u32,
    path: &Path,
) -> Result<(), PlotError> {
    if !(1..=MAX_CAMERA_SCALE).contains(&scale) {
        return Err(PlotError(format!(
            "the camera image's scale must be 1 to {MAX_CAMERA_SCALE}, got {scale}"
        )));
    }
    let s = scale;
    let (w, h) = (image.width as u32 * s, image.height as u32 * s);
    let extra = if fits.is_some() {
        BAR_ROWS as u32 * s
    } else {
        0
    };
    // Each is within bounds alone; together they may not be, and then it
    // is the scale that the user can change.
    let pixels = u64::from(w) * u64::from(h + extra);
    if pixels > MAX_PIXELS {
        return Err(PlotError(format!(
            "the camera image's scale {scale} makes a {w} x {} picture, over {MAX_PIXELS} \
             pixels: use a smaller --scale",
            h + extra
        )));
    }
    let root = bitmap_area(path, (w, h + extra))?;
    root.fill(&WHITE).map_err(err)?;
    for y in 0..image.height {
        for x in 0..image.width {
            let p = image
                .pixel(x, y)
                .map(|c| (c.clamp(0.0, 1.0) * 255.0).round() as u8);
            let (x0, y0) = ((x as u32 * s) as i32, (y as u32 * s) as i32);
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + s as i32, y0 + s as i32)],
                RGBColor(p[0], p[1], p[2]).filled(),
            ))
            .map_err(err)?;
        }
    }
    if let Some(f) = fits {
        let colours = [BLACK, BLACK, BLACK, RED, RED, GREEN, GREEN];
        let slot = w as f64 / 7.0;
        let top = h as i32 + 2;
        let full = (extra as i32 - 4).max(1);
        for (k, (v, c)) in f.to_array().iter().zip(colours).enumerate() {
            let x0 = (k as f64 * slot + 0.15 * slot) as i32;
            let x1 = ((k as f64 + 1.0) * slot - 0.15 * slot) as i32;
            let y1 = top + full;
            let y0 = y1 - (v.clamp(0.0, 1.0) * full as f64).round() as i32;
            root.draw(&Rectangle::new(
                [(x0, top), (x1, y1)],
                RGBColor(220, 220, 220).filled(),
            ))
            .map_err(err)?;
            root.draw(&Rectangle::new([(x0, y0), (x1, y1)], c.filled()))
                .map_err(err)?;
        }
    }
    present(&root, path)
}

/// One episode for the top view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopViewEpisode {
    pub station: StationPose,
    /// Poses from the start on.
    pub trajectory: Vec<Pose>,
    /// Drawn in blue if true, orange otherwise.
    pub docked: bool,
}

fn surface_colour(s: Surface) -> RGBColor {
    match s {
        Surface::Grey => RGBColor(150, 150, 150),
        Surface::Black => RGBColor(0, 0, 0),
        Surface::Body => RGBColor(115, 128, 153),
        Surface::GreenStripes => RGBColor(20, 170, 40),
        Surface::RedStripes => RGBColor(210, 30, 30),
    }
}

/// Saves a top view of the arena, `px_per_cm` pixels per cm, with each
/// episode's station and trajectory (robot discs at every pose, a heading
/// tick on each).
pub fn save_top_view_png(
    config: &SimConfig,
    episodes: &[TopViewEpisode],
    px_per_cm: u32,
    path: &Path,
) -> Result<(), PlotError> {
    let root = bitmap_area(path, top_view_size(config, px_per_cm))?;
    draw_top_view(&root, config, episodes, px_per_cm)?;
    present(&root, path)
}

/// Pixel size of one top view at `px_per_cm`.
pub fn top_view_size(config: &SimConfig, px_per_cm: u32) -> (u32, u32) {
    let k = px_per_cm.max(1) as f64;
    (
        ((config.arena.width + 2.0 * TOP_MARGIN) * k) as u32,
        ((config.arena.depth + 2.0 * TOP_MARGIN) * k) as u32,
    )
}

/// Margin around the arena in a top view, in cm.
const TOP_MARGIN: f64 = 2.0;

/// Draws a top view into an existing drawing area (its top-left corner),
/// so several views can share one picture, like the paper's Fig. 7.
pub fn draw_top_view<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    config: &SimConfig,
    episodes: &[TopViewEpisode],
    px_per_cm: u32,
) -> Result<(), PlotError> {
    let k = px_per_cm.max(1) as f64;
    let margin = TOP_MARGIN;
    let ad = config.arena.depth;
    root.fill(&WHITE).map_err(err)?;
    // World (x right, y up) to pixels.
    let px = |x: f64, y: f64| (((x + margin) * k) as i32, ((ad + margin - y) * k) as i32);
    let radius = (config.robot.radius * k) as i32;
    let arena = World::new(
        config,
        StationPose {
            back_x: 0.0,
            back_y: 0.0,
            axis_angle: 0.0,
        },
    );
    for seg in &arena.segments[..4] {
        root.draw(&PathElement::new(
            vec![px(seg.a.x, seg.a.y), px(seg.b.x, seg.b.y)],
            RGBColor(90, 90, 90).stroke_width(3),
        ))
        .map_err(err)?;
    }
    for ep in episodes {
        let world = World::new(config, ep.station);
        for seg in &world.segments[4..] {
            // The face that matters: inner colour where there is one.
            let s = if seg.right != Surface::Grey {
                seg.right
            } else {
                seg.left
            };
            root.draw(&PathElement::new(
                vec![px(seg.a.x, seg.a.y), px(seg.b.x, seg.b.y)],
                surface_colour(s).stroke_width(3),
            ))
            .map_err(err)?;
        }
        let colour = if ep.docked {
            RGBColor(30, 80, 220)
        } else {
            RGBColor(240, 140, 20)
        };
        let path_pts: Vec<_> = ep.trajectory.iter().map(|p| px(p.x, p.y)).collect();
        root.draw(&PathElement::new(path_pts, colour.stroke_width(2)))
            .map_err(err)?;
        for p in &ep.trajectory {
            root.draw(&Circle::new(
                px(p.x, p.y),
                radius,
                colour.mix(0.6).stroke_width(1),
            ))
            .map_err(err)?;
            let tip = (
                p.x + config.robot.radius * p.theta.cos(),
                p.y + config.robot.radius * p.theta.sin(),
            );
            root.draw(&PathElement::new(
                vec![px(p.x, p.y), px(tip.0, tip.1)],
                colour.stroke_width(1),
            ))
            .map_err(err)?;
        }
    }
    Ok(())
}
