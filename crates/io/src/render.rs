//! Rendering a governing field as a picture: colormap of φ, isocurves, direction
//! arrows, the target, and a colour bar.

mod colormap;
mod draw;
pub mod font;
mod isocurve;
mod plot;
mod swarm;

use std::path::Path;

use image::{Rgb, RgbImage};
use rayon::prelude::*;

pub use colormap::colormap;
pub use isocurve::{Segment, isocurve_segments, isocurves_at_levels};
pub use plot::{SERIES_COLOURS, Series, render_reach_plot};
pub use swarm::{
    ACTIVE_COLOUR, ARRIVED_COLOUR, AnimationOptions, BACKGROUND_COLOURS, LEFT_COLOUR,
    ROBOT_OUTLINE_COLOUR, RobotMark, STUCK_COLOUR, SwarmFrame, SwarmPainter, write_swarm_gif,
};

use crate::IoError;
use draw::Layer;

/// Colour of obstacle pixels (#2b2b2b).
pub const OBSTACLE_COLOUR: [u8; 3] = [0x2b, 0x2b, 0x2b];
/// Colour of free pixels whose φ is not finite, i.e. unreachable from the target (#c8c8c8).
pub const UNREACHABLE_COLOUR: [u8; 3] = [0xc8, 0xc8, 0xc8];
/// Width in output pixels of the colour bar strip added on the right of the picture.
pub const COLORBAR_WIDTH: u32 = 28;

const BAR_BACKGROUND: [u8; 3] = [255, 255, 255];
const ISO_COLOUR: [u8; 3] = [255, 255, 255];
const ISO_OPACITY: f64 = 0.7;
const ARROW_COLOUR: [u8; 3] = [0, 0, 0];
const ARROW_OPACITY: f64 = 0.85;
const HALO_COLOUR: [u8; 3] = [255, 255, 255];
const TARGET_COLOUR: [u8; 3] = [230, 25, 35];

/// What to draw; all slices are row-major `height × width` (index `y * width + x`).
#[derive(Debug, Clone, Copy)]
pub struct FieldView<'a> {
    /// Number of columns of the map.
    pub width: usize,
    /// Number of rows of the map.
    pub height: usize,
    /// Elements from one row to the next in the slices below: `width` for row-major
    /// arrays, more for padded storage.
    pub stride: usize,
    /// Index of node `(0, 0)` in the slices; node `(x, y)` is at
    /// `offset + y * stride + x`.
    pub offset: usize,
    /// `false` = obstacle.
    pub free: &'a [bool],
    /// Scalar field; NaN on obstacles and on free nodes not connected to the target.
    pub phi: &'a [f64],
    /// Unit vector `(ux, uy)` per node (x right, y down); NaN where undefined,
    /// `[0, 0]` on target nodes. Arrows are skipped where it is NaN or zero.
    pub direction: &'a [[f64; 2]],
    /// Target centre `(x, y)` in pixel (node) coordinates.
    pub target: [f64; 2],
    /// Target radius in map pixels; 0 = a single node.
    pub target_radius: f64,
}

impl FieldView<'_> {
    /// The slice index of node `(x, y)`.
    fn at(&self, x: usize, y: usize) -> usize {
        self.offset + y * self.stride + x
    }
}

/// How to draw a [`FieldView`].
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    /// Output pixels per map pixel. `None` = auto: the largest integer in `1..=4` keeping
    /// the longer side at most 1200 px (at least 1). See [`RenderOptions::scale_for`].
    pub scale: Option<u32>,
    /// Number of isocurves, evenly spaced strictly between the minimum and maximum finite
    /// φ (default 24; 0 = none).
    pub isocurves: usize,
    /// Map pixels between arrows. `None` = auto: about 40 arrows along the longer side,
    /// at least 4 px apart. See [`RenderOptions::arrow_spacing_for`].
    pub arrow_spacing: Option<f64>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            scale: None,
            isocurves: 24,
            arrow_spacing: None,
        }
    }
}

impl RenderOptions {
    /// The scale used for a `width × height` map.
    pub fn scale_for(&self, width: usize, height: usize) -> u32 {
        self.scale.unwrap_or_else(|| {
            let longer = width.max(height).max(1);
            (1200 / longer).clamp(1, 4) as u32
        })
    }

    /// The arrow spacing (map pixels) used for a `width × height` map.
    pub fn arrow_spacing_for(&self, width: usize, height: usize) -> f64 {
        self.arrow_spacing
            .unwrap_or_else(|| (width.max(height) as f64 / 40.0).max(4.0))
    }

    /// Whether a picture of a `width × height` map can be drawn with these options:
    /// the errors of [`render_field`] that depend on them (a scale of 0, a picture
    /// over 30,000 pixels wide or high), so that a caller can refuse them before
    /// writing anything.
    pub fn check(&self, width: usize, height: usize) -> Result<(), IoError> {
        let fail = |reason: String| Err(IoError::Render { reason });
        if self.scale_for(width, height) == 0 {
            return fail("scale must be at least 1".into());
        }
        let (out_w, out_h) = self.output_size(width, height);
        if out_w > 30_000 || out_h > 30_000 {
            return fail(format!(
                "the picture would be {out_w}×{out_h} pixels; use a smaller scale"
            ));
        }
        Ok(())
    }

    /// Size `(width, height)` in pixels of the picture [`render_field`] makes for a
    /// `width × height` map: `(width·scale + COLORBAR_WIDTH, height·scale)`.
    pub fn output_size(&self, width: usize, height: usize) -> (u64, u64) {
        let s = u64::from(self.scale_for(width, height));
        (
            width as u64 * s + u64::from(COLORBAR_WIDTH),
            height as u64 * s,
        )
    }
}

/// The picture of a solved field as `swarmsteer field` draws it (`field.png`): φ as
/// colour over the free space, isocurves, direction arrows, the target.
///
/// # Errors
/// As [`render_field`].
pub fn field_picture(
    field: &swarmsteer_core::Field<2>,
    opts: &RenderOptions,
) -> Result<RgbImage, IoError> {
    // Straight from the padded storage: no copy of the arrays.
    let grid = field.grid();
    let layout = grid.layout();
    let [width, height] = grid.shape();
    let view = FieldView {
        width,
        height,
        stride: layout.strides[1],
        offset: layout.index([0, 0]),
        free: grid.free_padded(),
        phi: field.padded_phi(),
        direction: field.padded_direction(),
        target: field.target().position,
        target_radius: field.target().radius,
    };
    render_field(&view, opts)
}

/// Draws the field.
///
/// Free space is coloured by φ with [`colormap`] (low = dark blue, high = yellow),
/// interpolated bilinearly between finite free nodes when scaled up; obstacles are
/// [`OBSTACLE_COLOUR`], unreachable free nodes [`UNREACHABLE_COLOUR`]. On top come
/// white isocurves, black arrows along `direction` on a regular lattice, the target as
/// a red ring with a dot, and a colour bar ([`COLORBAR_WIDTH`] px, low at the bottom)
/// on the right.
///
/// Errors if the map is empty, a slice is too short for `width`, `height`, `stride`
/// and `offset` (or `stride < width`), the scale is 0, or the picture would be too
/// large.
pub fn render_field(view: &FieldView, opts: &RenderOptions) -> Result<RgbImage, IoError> {
    let (w, h) = (view.width, view.height);
    let fail = |reason: String| Err(IoError::Render { reason });
    if w == 0 || h == 0 {
        return fail(format!("the map is empty ({w}×{h})"));
    }
    if view.stride < w {
        return fail(format!(
            "the row stride {} is less than the width {w}",
            view.stride
        ));
    }
    let n = (h - 1)
        .checked_mul(view.stride)
        .and_then(|v| v.checked_add(view.offset + w))
        .ok_or_else(|| IoError::Render {
            reason: "map too large".into(),
        })?;
    for (name, len) in [
        ("free", view.free.len()),
        ("phi", view.phi.len()),
        ("direction", view.direction.len()),
    ] {
        if len < n {
            return fail(format!(
                "'{name}' has {len} values but the map ({w}×{h}, stride {}, offset {}) needs {n}",
                view.stride, view.offset
            ));
        }
    }
    opts.check(w, h)?;
    let s = opts.scale_for(w, h);
    let (out_w, out_h) = opts.output_size(w, h);
    let (out_w, out_h) = (out_w as u32, out_h as u32);
    let map_w = w as u32 * s;

    let finite = |i: usize| view.free[i] && view.phi[i].is_finite();
    let (lo, hi) = (0..h)
        .into_par_iter()
        .map(|y| {
            (0..w)
                .map(|x| view.at(x, y))
                .filter(|&i| finite(i))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
                    (lo.min(view.phi[i]), hi.max(view.phi[i]))
                })
        })
        .reduce(
            || (f64::INFINITY, f64::NEG_INFINITY),
            |(lo, hi), (a, b)| (lo.min(a), hi.max(b)),
        );
    let range = hi - lo;
    let normalise = |v: f64| if range > 0.0 { (v - lo) / range } else { 0.0 };

    let mut img = RgbImage::from_pixel(out_w, out_h, Rgb(BAR_BACKGROUND));
    let sf = f64::from(s);

    // Base colours, row by row in parallel. The bilinear columns (left node, right
    // node, weight of the right one) are the same on every row: computed once.
    let columns: Vec<(usize, usize, f64)> = if s == 1 {
        Vec::new()
    } else {
        (0..map_w)
            .map(|px| {
                let mx = (f64::from(px) + 0.5) / sf - 0.5;
                let x0 = (mx.floor().max(0.0) as usize).min(w - 1);
                let x1 = (x0 + 1).min(w - 1);
                (x0, x1, (mx - x0 as f64).clamp(0.0, 1.0))
            })
            .collect()
    };
    let row_bytes = 3 * out_w as usize;
    let buf: &mut [u8] = &mut img;
    buf.par_chunks_mut(row_bytes)
        .enumerate()
        .for_each(|(py, row)| {
            let py = py as u32;
            let ny = (py / s) as usize;
            let my = (f64::from(py) + 0.5) / sf - 0.5;
            let y0 = (my.floor().max(0.0) as usize).min(h - 1);
            let y1 = (y0 + 1).min(h - 1);
            let fy = (my - y0 as f64).clamp(0.0, 1.0);
            // The node of output column px is px / s, counted rather than divided.
            let (mut nx, mut sub) = (0usize, 0u32);
            for px in 0..map_w {
                if sub == s {
                    (nx, sub) = (nx + 1, 0);
                }
                sub += 1;
                let i = view.at(nx, ny);
                let colour = if !view.free[i] {
                    OBSTACLE_COLOUR
                } else if !view.phi[i].is_finite() {
                    UNREACHABLE_COLOUR
                } else if s == 1 {
                    // One pixel per node: the bilinear weights below would be (1, 0, 0, 0).
                    colormap(normalise(view.phi[i]))
                } else {
                    let (x0, x1, fx) = columns[px as usize];
                    let mut sum = 0.0;
                    let mut weight = 0.0;
                    for (x, y, wt) in [
                        (x0, y0, (1.0 - fx) * (1.0 - fy)),
                        (x1, y0, fx * (1.0 - fy)),
                        (x0, y1, (1.0 - fx) * fy),
                        (x1, y1, fx * fy),
                    ] {
                        let j = view.at(x, y);
                        if wt > 0.0 && finite(j) {
                            sum += wt * view.phi[j];
                            weight += wt;
                        }
                    }
                    let v = if weight > 0.0 {
                        sum / weight
                    } else {
                        view.phi[i]
                    };
                    colormap(normalise(v))
                };
                let k = 3 * px as usize;
                row[k..k + 3].copy_from_slice(&colour);
            }
        });

    let to_out = |p: [f64; 2]| [(p[0] + 0.5) * sf, (p[1] + 0.5) * sf];

    // Isocurves.
    if range > 0.0 && opts.isocurves > 0 {
        let mut layer = Layer::new(out_w, out_h);
        let line_w = if s >= 3 { 1.3 } else { 1.0 };
        let levels: Vec<f64> = (1..=opts.isocurves)
            .map(|k| lo + range * k as f64 / (opts.isocurves + 1) as f64)
            .collect();
        let rows = isocurve::Rows {
            width: w,
            height: h,
            stride: view.stride,
            offset: view.offset,
        };
        for [a, b] in isocurve::isocurves_in(rows, view.phi, &levels) {
            layer.line(to_out(a), to_out(b), line_w);
        }
        layer.composite(&mut img, ISO_COLOUR, ISO_OPACITY);
    }

    // Arrows, over a faint light halo so they stay visible on dark colours.
    let spacing = opts.arrow_spacing_for(w, h);
    if spacing.is_finite() && spacing > 0.0 {
        let mut halo = Layer::grown(out_w, out_h, 1.0);
        let mut layer = Layer::new(out_w, out_h);
        let len = 0.8 * spacing * sf;
        let shaft_w = (0.3 * sf).clamp(1.0, 1.6);
        let head_len = (0.35 * len).clamp(2.5_f64.min(0.5 * len), 0.5 * len);
        let head_half = 0.4 * head_len;
        let mut gy = spacing / 2.0;
        while gy < h as f64 {
            let mut gx = spacing / 2.0;
            while gx < w as f64 {
                let (nx, ny) = (gx.floor() as usize, gy.floor() as usize);
                let i = view.at(nx, ny);
                let [ux, uy] = view.direction[i];
                let norm = ux.hypot(uy);
                if view.free[i] && norm.is_finite() && norm > 1e-12 {
                    let u = [ux / norm, uy / norm];
                    let c = to_out([nx as f64, ny as f64]);
                    let at = |t: f64| [c[0] + u[0] * t, c[1] + u[1] * t];
                    let (tail, tip) = (at(-len / 2.0), at(len / 2.0));
                    let base = at(len / 2.0 - head_len);
                    let shaft_end = at(len / 2.0 - 0.7 * head_len);
                    let nrm = [-u[1] * head_half, u[0] * head_half];
                    let head = [
                        tip,
                        [base[0] + nrm[0], base[1] + nrm[1]],
                        [base[0] - nrm[0], base[1] - nrm[1]],
                    ];
                    for l in [&mut halo, &mut layer] {
                        l.line(tail, shaft_end, shaft_w);
                        l.triangle(head);
                    }
                }
                gx += spacing;
            }
            gy += spacing;
        }
        halo.composite(&mut img, HALO_COLOUR, 0.25);
        layer.composite(&mut img, ARROW_COLOUR, ARROW_OPACITY);
    }

    // Target: red ring and dot over a white halo.
    if view.target.iter().all(|v| v.is_finite()) {
        let c = to_out(view.target);
        let radius = view.target_radius.max(3.0) * sf;
        let ring_w = (0.5 * sf).max(1.5);
        let dot_r = (0.6 * sf).max(1.5);
        let mut halo = Layer::grown(out_w, out_h, 1.5);
        let mut layer = Layer::new(out_w, out_h);
        for l in [&mut halo, &mut layer] {
            l.ring(c, radius, ring_w);
            l.disk(c, dot_r);
        }
        halo.composite(&mut img, HALO_COLOUR, 0.8);
        layer.composite(&mut img, TARGET_COLOUR, 1.0);
    }

    draw_colour_bar(&mut img, map_w);
    Ok(img)
}

/// Draws the gradient strip (low at the bottom) with a thin dark frame.
fn draw_colour_bar(img: &mut RgbImage, x_start: u32) {
    let h = img.height();
    let margin_y = (h / 12).min(10);
    let (x0, x1) = (x_start + 9, x_start + COLORBAR_WIDTH - 7); // frame, inclusive
    let (y0, y1) = (margin_y, h.saturating_sub(margin_y + 1));
    if y1 <= y0 + 2 {
        return;
    }
    for y in y0..=y1 {
        for x in x0..=x1 {
            let colour = if x == x0 || x == x1 || y == y0 || y == y1 {
                OBSTACLE_COLOUR
            } else {
                colormap(f64::from(y1 - 1 - y) / f64::from(y1 - y0 - 2).max(1.0))
            };
            img.put_pixel(x, y, Rgb(colour));
        }
    }
}

/// Saves `img` as a PNG file.
/// The file is written whole or not at all (see [`write_atomic`](crate::write_atomic)).
pub fn save_png(path: &Path, img: &RgbImage) -> Result<(), IoError> {
    use image::ImageEncoder as _;
    crate::write_atomic(path, |w| {
        image::codecs::png::PngEncoder::new(w)
            .write_image(
                img.as_raw(),
                img.width(),
                img.height(),
                image::ExtendedColorType::Rgb8,
            )
            .map_err(std::io::Error::other)
    })
}

#[cfg(test)]
mod tests;
