//! Pictures of a pour, drawn in software with plotters (no GPU, no system fonts): a side view,
//! glasses as outlines, each ball a disc coloured by the glass it ends in. PNG frames and an
//! animated GIF, each written to a temporary name and renamed.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Result, SimError};
use crate::scene::{Frame, Place, SceneConfig};

const W: u32 = 640;
const H: u32 = 480;

fn plot_err(file: &Path, e: impl std::fmt::Display) -> SimError {
    SimError::Plot {
        file: file.display().to_string(),
        message: e.to_string(),
    }
}

/// The colour of a ball by where it ends.
pub fn colour(place: Place) -> RGBColor {
    const RECEIVERS: [RGBColor; 6] = [
        RGBColor(230, 120, 20),
        RGBColor(40, 160, 60),
        RGBColor(200, 40, 40),
        RGBColor(150, 90, 190),
        RGBColor(140, 90, 60),
        RGBColor(220, 100, 180),
    ];
    match place {
        Place::Source => RGBColor(30, 100, 200),
        Place::Receiver(k) => RECEIVERS[k % RECEIVERS.len()],
        Place::Spilled => RGBColor(150, 150, 150),
    }
}

/// The view: x from the held glass's far wall to past the last receiver, y from below the
/// receivers to above the tilted glass (cm).
fn view(c: &SceneConfig) -> ((f64, f64), (f64, f64)) {
    let x0 = -c.source.radius - c.source.height * 0.3 - 1.0;
    let x1 = c.receiver_x(c.receivers - 1) + c.receiver.radius + 2.0;
    let y0 = c.receiver_bottom() - 1.0;
    let y1 = c.source.height + c.source.radius + c.source.height * 0.9;
    // keep the aspect ratio of the image
    let (w, h) = (x1 - x0, y1 - y0);
    let aspect = W as f64 / H as f64;
    if w / h > aspect {
        let pad = (w / aspect - h) / 2.0;
        ((x0, x1), (y0 - pad, y1 + pad))
    } else {
        let pad = (h * aspect - w) / 2.0;
        ((x0 - pad, x1 + pad), (y0, y1))
    }
}

/// The outline (inner wall lines and bottom) of the held glass at a frame's pose.
fn source_outline(c: &SceneConfig, f: &Frame) -> Vec<(f64, f64)> {
    let (r, h) = (c.source.radius, c.source.height);
    let pivot = (f.offset_cm + r + c.wall_cm, f.lift_cm + h);
    let a = -f.tilt_deg.to_radians();
    let place = |x: f64, y: f64| {
        let (dx, dy) = (x + f.offset_cm - pivot.0, y + f.lift_cm - pivot.1);
        (
            pivot.0 + dx * a.cos() - dy * a.sin(),
            pivot.1 + dx * a.sin() + dy * a.cos(),
        )
    };
    vec![place(-r, h), place(-r, 0.0), place(r, 0.0), place(r, h)]
}

fn draw(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    c: &SceneConfig,
    f: &Frame,
    places: &[Place],
    radii: &[f32],
    file: &Path,
) -> Result<()> {
    area.fill(&WHITE).map_err(|e| plot_err(file, e))?;
    let ((x0, x1), (y0, y1)) = view(c);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("t = {:.2} s, tilt {:.1}°", f.t, f.tilt_deg),
            ("sans-serif", 18),
        )
        .margin(6)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| plot_err(file, e))?;
    let px_per_cm = (W as f64 - 12.0) / (x1 - x0);
    chart
        .draw_series(
            f.balls
                .iter()
                .zip(places)
                .zip(radii)
                .map(|((&[x, y, _], &p), &r)| {
                    let size = ((r as f64) * px_per_cm).round().max(1.0) as i32;
                    Circle::new((x as f64, y as f64), size, colour(p).filled())
                }),
        )
        .map_err(|e| plot_err(file, e))?;
    let outline = ShapeStyle::from(&BLACK).stroke_width(2);
    chart
        .draw_series(std::iter::once(PathElement::new(
            source_outline(c, f),
            outline,
        )))
        .map_err(|e| plot_err(file, e))?;
    for k in 0..c.receivers {
        let (cx, b, rr, hh) = (
            c.receiver_x(k),
            c.receiver_bottom(),
            c.receiver.radius,
            c.receiver.height,
        );
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (cx - rr, b + hh),
                    (cx - rr, b),
                    (cx + rr, b),
                    (cx + rr, b + hh),
                ],
                outline,
            )))
            .map_err(|e| plot_err(file, e))?;
    }
    Ok(())
}

/// Draws to a temporary file and renames it ([`barkeep_pour::figures::draw_atomic`]).
fn atomic(path: &Path, write: impl Fn(&Path) -> Result<()>) -> Result<()> {
    barkeep_pour::figures::draw_atomic(path, &|tmp| {
        write(tmp).map_err(|e| barkeep_pour::PourError::Plot {
            file: path.display().to_string(),
            message: e.to_string(),
        })
    })
    .map_err(SimError::from)
}

/// Writes `frame` as a PNG at `path`.
pub fn write_png(
    path: &Path,
    c: &SceneConfig,
    frame: &Frame,
    places: &[Place],
    radii: &[f32],
) -> Result<()> {
    barkeep_pour::figures::ensure_font();
    atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (W, H)).into_drawing_area();
        draw(&root, c, frame, places, radii, path)?;
        root.present().map_err(|e| plot_err(path, e))
    })
}

/// Writes the frames whose times are closest to `times` as `frame_NN.png` in `dir`; returns
/// the files.
pub fn write_frames(
    dir: &Path,
    c: &SceneConfig,
    frames: &[Frame],
    places: &[Place],
    radii: &[f32],
    times: &[f64],
) -> Result<Vec<PathBuf>> {
    barkeep_pomdp::io::ensure_output_dir(dir).map_err(SimError::from_pomdp)?;
    let mut out = Vec::new();
    for (n, &t) in times.iter().enumerate() {
        let Some(f) = frames
            .iter()
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
        else {
            break;
        };
        let p = dir.join(format!("frame_{n:02}.png"));
        write_png(&p, c, f, places, radii)?;
        out.push(p);
    }
    Ok(out)
}

/// Writes every frame into an animated GIF at `path` (`delay_ms` between frames).
pub fn write_gif(
    path: &Path,
    c: &SceneConfig,
    frames: &[Frame],
    places: &[Place],
    radii: &[f32],
    delay_ms: u32,
) -> Result<()> {
    if frames.is_empty() {
        return Err(SimError::invalid("frames", "none were recorded"));
    }
    barkeep_pour::figures::ensure_font();
    atomic(path, |tmp| {
        let root = BitMapBackend::gif(tmp, (W, H), delay_ms)
            .map_err(|e| plot_err(path, e))?
            .into_drawing_area();
        for f in frames {
            draw(&root, c, f, places, radii, path)?;
            root.present().map_err(|e| plot_err(path, e))?;
        }
        Ok(())
    })
}
