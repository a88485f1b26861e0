//! Pictures of a pour, drawn in software with plotters (no GPU, no system fonts), each ball a
//! disc coloured by the glass it ends in, and the arm, when one holds the glass, in grey:
//!
//! - [`View::Side`], a side-on view: glasses as outlines, the arm's links projected on it;
//! - [`View::Perspective`], a pinhole camera above and to the side of the row, looking at the
//!   glasses and the arm behind them (a side-on cross-section hides the arm): the balls and the
//!   arm's links drawn far to near, the glasses as wireframes over them.
//!
//! PNG frames and an animated GIF, each written to a temporary name and renamed.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Result, SimError};
use crate::scene::{Frame, Place, SceneConfig};

const W: u32 = 640;
const H: u32 = 480;

/// How a frame is seen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// Side on, along the row's depth (z).
    #[default]
    Side,
    /// A perspective camera above and to the side, showing the arm.
    Perspective,
}

const ARM: RGBColor = RGBColor(150, 150, 165);
const HAND: RGBColor = RGBColor(90, 90, 105);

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

/// What one picture shows: the scene, the frame, where each ball ends, the balls' radii, and the
/// file it is for (for errors).
struct Shot<'a> {
    c: &'a SceneConfig,
    f: &'a Frame,
    places: &'a [Place],
    radii: &'a [f32],
    file: &'a Path,
}

fn draw(area: &DrawingArea<BitMapBackend<'_>, Shift>, shot: &Shot<'_>) -> Result<()> {
    let Shot {
        c,
        f,
        places,
        radii,
        file,
    } = *shot;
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
    if let Some(arm) = &f.arm {
        // behind the glasses, faint: the links projected on the view, the hand darker
        let n = arm.segments.len();
        for (i, (a, b, r)) in arm.segments.iter().enumerate() {
            let colour = if i + 3 >= n {
                HAND.mix(0.55)
            } else {
                ARM.mix(0.22)
            };
            let width = ((2.0 * *r as f64) * px_per_cm).round().max(1.0) as u32;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(a[0] as f64, a[1] as f64), (b[0] as f64, b[1] as f64)],
                    ShapeStyle::from(&colour).stroke_width(width),
                )))
                .map_err(|e| plot_err(file, e))?;
        }
    }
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

/// A pinhole camera (scene cm).
struct Camera {
    eye: [f64; 3],
    right: [f64; 3],
    up: [f64; 3],
    forward: [f64; 3],
    focal_px: f64,
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

impl Camera {
    /// Above and in front of the row, to its right, looking at the glasses and the arm's base
    /// behind them.
    fn for_scene(c: &SceneConfig) -> Self {
        let mid = 0.5 * c.receiver_x(c.receivers - 1);
        let target = [mid, 12.0, -30.0];
        let eye = [mid + 60.0, 62.0, 72.0];
        let forward = unit(sub(target, eye));
        let right = unit(cross(forward, [0.0, 1.0, 0.0]));
        let up = cross(right, forward);
        Camera {
            eye,
            right,
            up,
            forward,
            focal_px: 560.0,
        }
    }

    /// Pixel coordinates and depth (cm) of a point; None behind the camera.
    fn project(&self, p: [f64; 3]) -> Option<(f64, f64, f64)> {
        let d = sub(p, self.eye);
        let z = dot(d, self.forward);
        if z < 1.0 {
            return None;
        }
        Some((
            W as f64 / 2.0 + self.focal_px * dot(d, self.right) / z,
            H as f64 / 2.0 + 20.0 - self.focal_px * dot(d, self.up) / z,
            z,
        ))
    }
}

/// A glass's rim and bottom circles and four wall lines, in scene cm, placed by `place`.
fn glass_wire(r: f64, h: f64, place: &dyn Fn([f64; 3]) -> [f64; 3]) -> Vec<Vec<[f64; 3]>> {
    let ring = |y: f64| -> Vec<[f64; 3]> {
        (0..=32)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / 32.0;
                place([r * a.cos(), y, r * a.sin()])
            })
            .collect()
    };
    let mut lines = vec![ring(0.0), ring(h)];
    for i in 0..4 {
        let a = std::f64::consts::FRAC_PI_4 + std::f64::consts::FRAC_PI_2 * i as f64;
        let (x, z) = (r * a.cos(), r * a.sin());
        lines.push(vec![place([x, 0.0, z]), place([x, h, z])]);
    }
    lines
}

fn draw_perspective(area: &DrawingArea<BitMapBackend<'_>, Shift>, shot: &Shot<'_>) -> Result<()> {
    let Shot {
        c,
        f,
        places,
        radii,
        file,
    } = *shot;
    let e = |e| plot_err(file, e);
    area.fill(&WHITE).map_err(e)?;
    let cam = Camera::for_scene(c);
    let pt = |p: [f64; 3]| {
        cam.project(p)
            .map(|(x, y, _)| (x.round() as i32, y.round() as i32))
    };
    // the table: a grid on its plane around the row and the arm
    let table = c.receiver_bottom() - 1.0;
    let x_last = c.receiver_x(c.receivers - 1);
    let grid = ShapeStyle::from(&RGBColor(225, 225, 225)).stroke_width(1);
    let (gx0, gx1, gz0, gz1) = (-30.0, x_last + 30.0, -90.0, 25.0);
    let mut x = gx0;
    while x <= gx1 + 1e-9 {
        if let (Some(a), Some(b)) = (pt([x, table, gz0]), pt([x, table, gz1])) {
            area.draw(&PathElement::new(vec![a, b], grid)).map_err(e)?;
        }
        x += 10.0;
    }
    let mut z = gz0;
    while z <= gz1 + 1e-9 {
        if let (Some(a), Some(b)) = (pt([gx0, table, z]), pt([gx1, table, z])) {
            area.draw(&PathElement::new(vec![a, b], grid)).map_err(e)?;
        }
        z += 10.0;
    }
    // balls and the arm's links, far to near
    enum Item {
        Ball(usize),
        Link(usize),
    }
    let mut items: Vec<(f64, Item)> = Vec::new();
    for (i, b) in f.balls.iter().enumerate() {
        if let Some((_, _, d)) = cam.project([b[0] as f64, b[1] as f64, b[2] as f64]) {
            items.push((d, Item::Ball(i)));
        }
    }
    let segments = f.arm.as_ref().map_or(&[][..], |a| &a.segments[..]);
    for (i, (a, b, _)) in segments.iter().enumerate() {
        let m = [
            0.5 * (a[0] + b[0]) as f64,
            0.5 * (a[1] + b[1]) as f64,
            0.5 * (a[2] + b[2]) as f64,
        ];
        if let Some((_, _, d)) = cam.project(m) {
            items.push((d, Item::Link(i)));
        }
    }
    items.sort_by(|a, b| b.0.total_cmp(&a.0));
    let n = segments.len();
    for (depth, item) in items {
        match item {
            Item::Ball(i) => {
                let b = f.balls[i];
                if let Some(p) = pt([b[0] as f64, b[1] as f64, b[2] as f64]) {
                    let size = (radii[i] as f64 * cam.focal_px / depth).round().max(1.0) as i32;
                    area.draw(&Circle::new(p, size, colour(places[i]).filled()))
                        .map_err(e)?;
                }
            }
            Item::Link(i) => {
                let (a, b, r) = segments[i];
                let colour = if i + 3 >= n { HAND } else { ARM };
                let width = (2.0 * r as f64 * cam.focal_px / depth).round().max(1.0);
                let to = |p: [f32; 3]| pt([p[0] as f64, p[1] as f64, p[2] as f64]);
                if let (Some(pa), Some(pb)) = (to(a), to(b)) {
                    let style = ShapeStyle::from(&colour)
                        .filled()
                        .stroke_width(width as u32);
                    area.draw(&PathElement::new(vec![pa, pb], style))
                        .map_err(e)?;
                    for p in [pa, pb] {
                        area.draw(&Circle::new(p, (width / 2.0) as i32, style))
                            .map_err(e)?;
                    }
                }
            }
        }
    }
    // the glasses over them, as wireframes
    let wire = ShapeStyle::from(&BLACK).stroke_width(1);
    let mut wires = Vec::new();
    for k in 0..c.receivers {
        let (cx, b) = (c.receiver_x(k), c.receiver_bottom());
        wires.extend(glass_wire(c.receiver.radius, c.receiver.height, &|p| {
            [p[0] + cx, p[1] + b, p[2]]
        }));
    }
    let pose = crate::robot::glass_pose(c, f.offset_cm, f.lift_cm, f.tilt_deg);
    wires.extend(glass_wire(c.source.radius, c.source.height, &|p| {
        let q = pose * nalgebra::Point3::new(p[0] * 0.01, p[1] * 0.01, p[2] * 0.01);
        [q.x * 100.0, q.y * 100.0, q.z * 100.0]
    }));
    for line in wires {
        let px: Vec<(i32, i32)> = line.into_iter().filter_map(pt).collect();
        area.draw(&PathElement::new(px, wire)).map_err(e)?;
    }
    area.draw(&Text::new(
        format!("t = {:.2} s, tilt {:.1}°", f.t, f.tilt_deg),
        (10, 10),
        ("sans-serif", 18).into_font(),
    ))
    .map_err(e)?;
    Ok(())
}

fn draw_view(
    view: View,
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    shot: &Shot<'_>,
) -> Result<()> {
    match view {
        View::Side => draw(area, shot),
        View::Perspective => draw_perspective(area, shot),
    }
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

/// Writes `frame` as a PNG at `path`, seen from `view`.
pub fn write_png(
    path: &Path,
    view: View,
    c: &SceneConfig,
    frame: &Frame,
    places: &[Place],
    radii: &[f32],
) -> Result<()> {
    barkeep_pour::figures::ensure_font();
    atomic(path, |tmp| {
        let root = BitMapBackend::new(tmp, (W, H)).into_drawing_area();
        let shot = Shot {
            c,
            f: frame,
            places,
            radii,
            file: path,
        };
        draw_view(view, &root, &shot)?;
        root.present().map_err(|e| plot_err(path, e))
    })
}

/// Writes the frames whose times are closest to `times` as `frame_NN.png` in `dir` (seen from
/// `view`); returns the files.
pub fn write_frames(
    dir: &Path,
    view: View,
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
        write_png(&p, view, c, f, places, radii)?;
        out.push(p);
    }
    Ok(out)
}

/// Writes every frame into an animated GIF at `path` (`delay_ms` between frames), seen from
/// `view`.
pub fn write_gif(
    path: &Path,
    view: View,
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
            let shot = Shot {
                c,
                f,
                places,
                radii,
                file: path,
            };
            draw_view(view, &root, &shot)?;
            root.present().map_err(|e| plot_err(path, e))?;
        }
        Ok(())
    })
}
