//! An animated GIF of the swarm moving over a picture of the field.
//!
//! The background is downscaled, dimmed and quantised once (median cut) to at most
//! [`BACKGROUND_COLOURS`] colours; the remaining palette entries are reserved for the
//! robots, the direction inset and its label. Frames are written as indexed pixels with
//! the `gif` crate; every frame after the first only stores the rectangle that changed,
//! with unchanged pixels transparent, so files stay small and encoding fast.

use std::collections::HashMap;
use std::path::Path;

use image::RgbImage;
use image::imageops::{self, FilterType};

use super::draw::Layer;
use super::font;
use crate::IoError;

/// What a robot is doing in a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotMark {
    /// Still moving towards the target.
    Active,
    /// Inside the target.
    Arrived,
    /// Not moving any more although it has not arrived.
    Stuck,
    /// Not connected to the target (its region of free space does not contain it).
    Left,
}

/// One frame: robot positions in map pixels (x right, y down) and the common direction
/// of this step.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmFrame {
    /// Simulation step shown in the label.
    pub step: usize,
    /// Robot positions `(x, y)` in map pixel (node) coordinates; non-finite ones are
    /// not drawn.
    pub positions: Vec<[f64; 2]>,
    /// One mark per robot, same length as `positions`.
    pub marks: Vec<RobotMark>,
    /// The global direction applied at this step (any length; only its direction is
    /// shown); `None`, zero or non-finite = no arrow.
    pub direction: Option<[f64; 2]>,
}

/// How to write the animation of [`write_swarm_gif`].
#[derive(Debug, Clone, PartialEq)]
pub struct AnimationOptions {
    /// The picture is downscaled so its width is at most this (default 640).
    pub max_width: u32,
    /// Delay between frames in 1/100 s (default 6). The last frame is held at least
    /// 1.5 s before the animation loops.
    pub frame_delay_cs: u16,
    /// At most this many frames are written (default 200; values below 2 count as 2);
    /// longer runs are subsampled evenly, keeping the first and last frame.
    pub max_frames: usize,
    /// Robot disk radius in output pixels (a 1-px dark outline is added around it).
    /// `None` = auto: `0.9 · scale` after downscaling, clamped to `1.5..=4`. See
    /// [`AnimationOptions::robot_radius_for`].
    pub robot_radius_px: Option<f64>,
}

impl Default for AnimationOptions {
    fn default() -> Self {
        Self {
            max_width: 640,
            frame_delay_cs: 6,
            max_frames: 200,
            robot_radius_px: None,
        }
    }
}

impl AnimationOptions {
    /// The robot radius (output pixels) used when one map pixel spans `output_scale`
    /// output pixels (after downscaling).
    pub fn robot_radius_for(&self, output_scale: f64) -> f64 {
        self.robot_radius_px
            .unwrap_or_else(|| (0.9 * output_scale).clamp(1.5, 4.0))
    }
}

/// Most palette entries used for the background; the rest are reserved.
pub const BACKGROUND_COLOURS: usize = 240;
/// Fill colour of [`RobotMark::Active`] robots.
pub const ACTIVE_COLOUR: [u8; 3] = [255, 255, 255];
/// Fill colour of [`RobotMark::Arrived`] robots.
pub const ARRIVED_COLOUR: [u8; 3] = [40, 235, 90];
/// Fill colour of [`RobotMark::Stuck`] robots.
pub const STUCK_COLOUR: [u8; 3] = [240, 40, 40];
/// Fill colour of [`RobotMark::Left`] robots.
pub const LEFT_COLOUR: [u8; 3] = [150, 150, 150];
/// Outline drawn around every robot.
pub const ROBOT_OUTLINE_COLOUR: [u8; 3] = [20, 20, 20];

/// Fraction of the background colour kept when dimming (the rest goes to black).
const DIM: f64 = 0.78;
/// Delay of the last frame, 1/100 s.
const FINAL_HOLD_CS: u16 = 150;

// Reserved palette indices.
const IDX_ACTIVE: u8 = 240;
const IDX_ARRIVED: u8 = 241;
const IDX_STUCK: u8 = 242;
const IDX_LEFT: u8 = 243;
const IDX_OUTLINE: u8 = 244;
/// Five ink levels from white (245) to black (249), for the inset and the label.
const IDX_INK: u8 = 245;
const INK_LEVELS: u8 = 5;
const IDX_WHITE: u8 = IDX_INK;
const IDX_BLACK: u8 = IDX_INK + INK_LEVELS - 1;
const IDX_TRANSPARENT: u8 = 250;

impl From<swarmsteer_core::sim::RobotState> for RobotMark {
    fn from(s: swarmsteer_core::sim::RobotState) -> Self {
        use swarmsteer_core::sim::RobotState;
        match s {
            RobotState::Active => RobotMark::Active,
            RobotState::Arrived => RobotMark::Arrived,
            RobotState::Unreachable => RobotMark::Left,
            RobotState::Stuck => RobotMark::Stuck,
        }
    }
}

impl SwarmFrame {
    /// The frame of `swarm` at `step`, under the common `direction` of that step.
    pub fn of(
        step: usize,
        swarm: &swarmsteer_core::sim::Swarm<2>,
        direction: Option<[f64; 2]>,
    ) -> Self {
        Self {
            step,
            positions: swarm.positions.clone(),
            marks: swarm.states.iter().map(|&s| s.into()).collect(),
            direction,
        }
    }
}

impl RobotMark {
    fn index(self) -> u8 {
        match self {
            RobotMark::Active => IDX_ACTIVE,
            RobotMark::Arrived => IDX_ARRIVED,
            RobotMark::Stuck => IDX_STUCK,
            RobotMark::Left => IDX_LEFT,
        }
    }
}

/// Writes an animated GIF of `frames` over `background`.
///
/// `background` is a picture of the map (e.g. [`render_field`](crate::render_field)'s
/// output) whose map area is the top-left `map_width·scale × map_height·scale` pixels
/// (`scale` output pixels per map pixel; the rest, e.g. a colour bar, is kept as is).
/// The picture is downscaled so its width is at most [`AnimationOptions::max_width`]
/// and dimmed slightly; robots are filled disks with a dark outline ([`ACTIVE_COLOUR`],
/// [`ARRIVED_COLOUR`], [`STUCK_COLOUR`], [`LEFT_COLOUR`]), clipped to the map area; a
/// white inset circle top-left shows the direction as an arrow, next to a label with
/// the step and the number of arrived robots. Frames beyond
/// [`AnimationOptions::max_frames`] are subsampled evenly (always keeping the first and
/// the last). The animation loops forever.
///
/// Errors ([`IoError::Animation`]) if there are no frames, a frame's `positions` and
/// `marks` differ in length, the map area does not fit in `background`, `scale` or
/// `max_width` is 0, or the robot radius is not positive; [`IoError::Write`] if the
/// file cannot be written.
pub fn write_swarm_gif(
    path: &Path,
    background: &RgbImage,
    map_width: usize,
    map_height: usize,
    scale: u32,
    frames: &[SwarmFrame],
    opts: &AnimationOptions,
) -> Result<(), IoError> {
    let fail = |reason: String| {
        Err(IoError::Animation {
            path: path.to_path_buf(),
            reason,
        })
    };
    if frames.is_empty() {
        return fail("there are no frames".into());
    }
    for (k, f) in frames.iter().enumerate() {
        if f.positions.len() != f.marks.len() {
            return fail(format!(
                "frame {k} (step {}) has {} positions but {} marks",
                f.step,
                f.positions.len(),
                f.marks.len()
            ));
        }
    }
    let chosen = subsample_indices(frames.len(), opts.max_frames);
    let sizing: Vec<&SwarmFrame> = chosen.iter().map(|&k| &frames[k]).collect();
    let painter = match SwarmPainter::build(background, map_width, map_height, scale, &sizing, opts)
    {
        Ok(p) => p,
        Err(reason) => return fail(reason),
    };
    let (ow, oh) = (painter.canvas.width as u32, painter.canvas.height as u32);
    let flat_palette: Vec<u8> = painter.palette.iter().flatten().copied().collect();
    let gif_err = |e: gif::EncodingError| match e {
        gif::EncodingError::Io(e) => e,
        other => std::io::Error::other(other),
    };
    // Written whole or not at all.
    crate::write_atomic(path, |w| {
        let mut encoder =
            gif::Encoder::new(w, ow as u16, oh as u16, &flat_palette).map_err(gif_err)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;

        let mut prev: Vec<u8> = Vec::new();
        let mut cur = painter.background.clone();
        let mut sub = Vec::new();
        for (n, &k) in chosen.iter().enumerate() {
            painter.paint(&frames[k], &mut cur);
            let delay = if n + 1 == chosen.len() {
                opts.frame_delay_cs.max(FINAL_HOLD_CS)
            } else {
                opts.frame_delay_cs
            };
            let mut gif_frame = gif::Frame {
                delay,
                dispose: gif::DisposalMethod::Keep,
                width: ow as u16,
                height: oh as u16,
                ..gif::Frame::default()
            };
            if prev.is_empty() {
                gif_frame.buffer = std::borrow::Cow::Borrowed(&cur);
                encoder.write_frame(&gif_frame).map_err(gif_err)?;
                prev = cur.clone();
                continue;
            }
            let width = painter.canvas.width;
            let [x0, y0, x1, y1] = changed_box(&prev, &cur, width).unwrap_or([0, 0, 0, 0]);
            sub.clear();
            for y in y0..=y1 {
                let row = y * width;
                for x in x0..=x1 {
                    let (p, c) = (prev[row + x], cur[row + x]);
                    sub.push(if p == c { IDX_TRANSPARENT } else { c });
                }
            }
            gif_frame.left = x0 as u16;
            gif_frame.top = y0 as u16;
            gif_frame.width = (x1 - x0 + 1) as u16;
            gif_frame.height = (y1 - y0 + 1) as u16;
            gif_frame.transparent = Some(IDX_TRANSPARENT);
            gif_frame.buffer = std::borrow::Cow::Borrowed(&sub);
            encoder.write_frame(&gif_frame).map_err(gif_err)?;
            std::mem::swap(&mut prev, &mut cur);
        }
        encoder.into_inner().map_err(gif_err)?.flush()
    })
}

/// Draws swarm frames as [`write_swarm_gif`] writes them: the background downscaled,
/// dimmed and quantised once, then per frame the robots, the direction inset and
/// the step label. [`SwarmPainter::rgb`] gives a frame as an RGB picture, pixel for
/// pixel the GIF's frame.
#[derive(Debug, Clone)]
pub struct SwarmPainter {
    canvas: Canvas,
    overlay: Overlay,
    /// The background as palette indices.
    background: Vec<u8>,
    /// 256 palette entries.
    palette: Vec<[u8; 3]>,
    radius: f64,
    /// Output pixels per map pixel along x and y.
    out_scale: [f64; 2],
}

impl SwarmPainter {
    /// A painter for frames over `background` (see [`write_swarm_gif`] for the
    /// arguments); the step label is sized for `sizing` (e.g. a frame with the last
    /// step and every robot), and reads "arrived a/n" when each has `n` robots.
    ///
    /// # Errors
    /// [`IoError::Frame`] when the map area does not fit the background, `scale` or
    /// the width limit is 0, the picture is too large, or a sizing frame's positions
    /// and marks differ in length.
    pub fn new(
        background: &RgbImage,
        map_width: usize,
        map_height: usize,
        scale: u32,
        sizing: &[SwarmFrame],
        opts: &AnimationOptions,
    ) -> Result<Self, IoError> {
        if let Some(f) = sizing.iter().find(|f| f.positions.len() != f.marks.len()) {
            return Err(IoError::Frame {
                reason: format!(
                    "a frame (step {}) has {} positions but {} marks",
                    f.step,
                    f.positions.len(),
                    f.marks.len()
                ),
            });
        }
        let refs: Vec<&SwarmFrame> = sizing.iter().collect();
        Self::build(background, map_width, map_height, scale, &refs, opts)
            .map_err(|reason| IoError::Frame { reason })
    }

    fn build(
        background: &RgbImage,
        map_width: usize,
        map_height: usize,
        scale: u32,
        sizing: &[&SwarmFrame],
        opts: &AnimationOptions,
    ) -> Result<Self, String> {
        let (bw, bh) = background.dimensions();
        if scale == 0 {
            return Err("scale must be at least 1".into());
        }
        if opts.max_width == 0 {
            return Err("max_width must be at least 1".into());
        }
        let (map_w_px, map_h_px) = (
            map_width as u64 * u64::from(scale),
            map_height as u64 * u64::from(scale),
        );
        if map_width == 0 || map_height == 0 || map_w_px > u64::from(bw) || map_h_px > u64::from(bh)
        {
            return Err(format!(
                "the map area {map_width}×{map_height} at scale {scale} ({map_w_px}×{map_h_px} px) \
             does not fit in the {bw}×{bh} background"
            ));
        }

        // Output size and background.
        let (ow, oh) = if bw > opts.max_width {
            let f = f64::from(opts.max_width) / f64::from(bw);
            (opts.max_width, ((f64::from(bh) * f).round() as u32).max(1))
        } else {
            (bw, bh)
        };
        if ow > u32::from(u16::MAX) || oh > u32::from(u16::MAX) {
            return Err(format!(
                "a GIF cannot be {ow}×{oh} pixels (at most 65535 per side)"
            ));
        }
        let bg = if (ow, oh) == (bw, bh) {
            background.clone()
        } else {
            imageops::resize(background, ow, oh, FilterType::Triangle)
        };
        let (sx, sy) = (f64::from(ow) / f64::from(bw), f64::from(oh) / f64::from(bh));
        let map_area = [
            ((map_w_px as f64 * sx).round() as usize).min(ow as usize),
            ((map_h_px as f64 * sy).round() as usize).min(oh as usize),
        ];
        let radius = opts.robot_radius_for(f64::from(scale) * sx);
        if !(radius.is_finite() && radius > 0.0) {
            return Err(format!("the robot radius must be positive, not {radius}"));
        }

        let dimmed: Vec<[u8; 3]> = bg
            .pixels()
            .map(|p| p.0.map(|c| (f64::from(c) * DIM).round() as u8))
            .collect();
        let mut palette = median_cut(&dimmed, BACKGROUND_COLOURS);
        let bg_idx = map_to_palette(&dimmed, &palette);
        palette.resize(256, [0, 0, 0]);
        for (i, c) in [
            (IDX_ACTIVE, ACTIVE_COLOUR),
            (IDX_ARRIVED, ARRIVED_COLOUR),
            (IDX_STUCK, STUCK_COLOUR),
            (IDX_LEFT, LEFT_COLOUR),
            (IDX_OUTLINE, ROBOT_OUTLINE_COLOUR),
            (IDX_TRANSPARENT, [255, 0, 255]),
        ] {
            palette[usize::from(i)] = c;
        }
        for k in 0..INK_LEVELS {
            let v = 255 - (u32::from(k) * 255 / u32::from(INK_LEVELS - 1)) as u8;
            palette[usize::from(IDX_INK + k)] = [v, v, v];
        }

        let canvas = Canvas {
            width: ow as usize,
            height: oh as usize,
            map_area,
        };
        let overlay = Overlay::new(&canvas, sizing);

        Ok(Self {
            canvas,
            overlay,
            background: bg_idx,
            palette,
            radius,
            out_scale: [f64::from(scale) * sx, f64::from(scale) * sy],
        })
    }

    /// Paint `frame` into `buf` (palette indices, the output's size).
    fn paint(&self, frame: &SwarmFrame, buf: &mut [u8]) {
        buf.copy_from_slice(&self.background);
        let [kx, ky] = self.out_scale;
        let to_out = |p: [f64; 2]| [(p[0] + 0.5) * kx, (p[1] + 0.5) * ky];
        self.canvas.draw_robots(buf, frame, self.radius, to_out);
        self.overlay.draw(buf, &self.canvas, frame);
    }

    /// Output size in pixels (width, height).
    pub fn size(&self) -> (u32, u32) {
        (self.canvas.width as u32, self.canvas.height as u32)
    }

    /// `frame` as an RGB picture: the GIF's frame, pixel for pixel.
    pub fn rgb(&self, frame: &SwarmFrame) -> RgbImage {
        let mut idx = vec![0u8; self.background.len()];
        self.paint(frame, &mut idx);
        let bytes: Vec<u8> = idx
            .iter()
            .flat_map(|&i| self.palette[usize::from(i)])
            .collect();
        let (w, h) = self.size();
        RgbImage::from_raw(w, h, bytes).expect("one RGB triple per pixel")
    }
}

/// Indices of the frames kept out of `n` when at most `max` (at least 2) are written:
/// all of them if they fit, else `max` evenly spaced ones including the first and last.
pub(crate) fn subsample_indices(n: usize, max: usize) -> Vec<usize> {
    let m = max.max(2);
    if n <= m {
        return (0..n).collect();
    }
    (0..m)
        .map(|k| ((k as f64 * (n - 1) as f64 / (m - 1) as f64).round() as usize).min(n - 1))
        .collect()
}

/// Inclusive bounding box `[x0, y0, x1, y1]` of the pixels that differ.
fn changed_box(a: &[u8], b: &[u8], width: usize) -> Option<[usize; 4]> {
    let mut bbox: Option<[usize; 4]> = None;
    for (y, (ra, rb)) in a.chunks_exact(width).zip(b.chunks_exact(width)).enumerate() {
        if ra == rb {
            continue;
        }
        let first = ra.iter().zip(rb).position(|(p, q)| p != q).unwrap_or(0);
        let last = width
            - 1
            - ra.iter()
                .zip(rb)
                .rev()
                .position(|(p, q)| p != q)
                .unwrap_or(0);
        bbox = Some(match bbox {
            None => [first, y, last, y],
            Some([x0, y0, x1, _]) => [x0.min(first), y0, x1.max(last), y],
        });
    }
    bbox
}

/// Geometry of the output picture.
#[derive(Debug, Clone)]
struct Canvas {
    width: usize,
    height: usize,
    /// Size of the (downscaled) map area at the top left, where robots are drawn.
    map_area: [usize; 2],
}

impl Canvas {
    /// Sets every pixel of the map area whose centre lies within `radius` of `c`.
    fn disk(&self, buf: &mut [u8], c: [f64; 2], radius: f64, index: u8) {
        let [mw, mh] = self.map_area;
        let r2 = radius * radius;
        let x0 = (c[0] - radius - 0.5).floor().max(0.0) as usize;
        let y0 = (c[1] - radius - 0.5).floor().max(0.0) as usize;
        let x1 = ((c[0] + radius).ceil().max(0.0) as usize).min(mw);
        let y1 = ((c[1] + radius).ceil().max(0.0) as usize).min(mh);
        for y in y0..y1 {
            let dy = y as f64 + 0.5 - c[1];
            for x in x0..x1 {
                let dx = x as f64 + 0.5 - c[0];
                if dx * dx + dy * dy <= r2 {
                    buf[y * self.width + x] = index;
                }
            }
        }
    }

    /// All outlines first, then the fills by mark (left, arrived, active, stuck on top),
    /// so dense swarms stay readable.
    fn draw_robots(
        &self,
        buf: &mut [u8],
        frame: &SwarmFrame,
        radius: f64,
        to_out: impl Fn([f64; 2]) -> [f64; 2],
    ) {
        let [mw, mh] = self.map_area;
        let pad = radius + 2.0;
        let visible: Vec<([f64; 2], RobotMark)> = frame
            .positions
            .iter()
            .zip(&frame.marks)
            .filter(|(p, _)| p[0].is_finite() && p[1].is_finite())
            .map(|(&p, &m)| (to_out(p), m))
            .filter(|(c, _)| {
                c[0] > -pad && c[1] > -pad && c[0] < mw as f64 + pad && c[1] < mh as f64 + pad
            })
            .collect();
        for (c, _) in &visible {
            self.disk(buf, *c, radius + 1.0, IDX_OUTLINE);
        }
        for mark in [
            RobotMark::Left,
            RobotMark::Arrived,
            RobotMark::Active,
            RobotMark::Stuck,
        ] {
            for (c, _) in visible.iter().filter(|(_, m)| *m == mark) {
                self.disk(buf, *c, radius, mark.index());
            }
        }
    }
}

/// The direction inset and the step label, drawn on top of every frame.
#[derive(Debug, Clone)]
struct Overlay {
    /// Inset circle centre and radius (output pixels).
    centre: [f64; 2],
    radius: f64,
    font_scale: u32,
    /// Label box `[x, y, width, height]`.
    label_box: [usize; 4],
    total: Option<usize>,
}

impl Overlay {
    fn new(canvas: &Canvas, sizing: &[&SwarmFrame]) -> Self {
        let short = canvas.map_area[0].min(canvas.map_area[1]) as f64;
        let radius = (0.075 * short).clamp(9.0, 26.0).round();
        let margin = 5.0;
        let centre = [margin + radius + 0.5, margin + radius + 0.5];
        let font_scale = if canvas.width >= 480 { 2 } else { 1 };
        // Same number of robots in every frame: show "arrived a/n".
        let n0 = sizing.first().map_or(0, |f| f.marks.len());
        let total = sizing
            .iter()
            .all(|f| f.marks.len() == n0)
            .then_some(n0)
            .filter(|&n| n > 0);
        let widest = sizing
            .iter()
            .map(|f| font::text_width(&Self::label(f, total), font_scale))
            .max()
            .unwrap_or(0) as usize;
        let pad = 3 * font_scale as usize;
        let h = font::text_height(font_scale) as usize + 2 * pad - font_scale as usize;
        let x = (centre[0] + radius + 4.0) as usize;
        let y = (centre[1] as usize).saturating_sub(h / 2);
        Self {
            centre,
            radius,
            font_scale,
            label_box: [x, y, widest + 2 * pad, h],
            total,
        }
    }

    fn label(frame: &SwarmFrame, total: Option<usize>) -> String {
        match total {
            Some(n) => {
                let arrived = frame
                    .marks
                    .iter()
                    .filter(|&&m| m == RobotMark::Arrived)
                    .count();
                let stuck = frame
                    .marks
                    .iter()
                    .filter(|&&m| m == RobotMark::Stuck)
                    .count();
                if stuck > 0 {
                    format!("step {}  arrived {arrived}/{n}  stuck {stuck}", frame.step)
                } else {
                    format!("step {}  arrived {arrived}/{n}", frame.step)
                }
            }
            None => format!("step {}", frame.step),
        }
    }

    fn draw(&self, buf: &mut [u8], canvas: &Canvas, frame: &SwarmFrame) {
        let (w, h) = (canvas.width, canvas.height);
        // Inset: render the arrow anti-aliased on a small white picture, then map its
        // grey levels to the ink entries inside the circle.
        let r = self.radius;
        let side = (2.0 * r + 3.0).ceil() as u32;
        let origin = [self.centre[0] - r - 1.0, self.centre[1] - r - 1.0];
        let local = [r + 1.0, r + 1.0];
        let mut pic = RgbImage::from_pixel(side, side, image::Rgb([255; 3]));
        let mut ring = Layer::new(side, side);
        ring.ring(local, r - 0.75, 1.5);
        ring.composite(&mut pic, [0, 0, 0], 0.55);
        let mut arrow = Layer::new(side, side);
        let dir = frame
            .direction
            .filter(|d| d[0].is_finite() && d[1].is_finite() && d[0].hypot(d[1]) > 1e-12);
        match dir {
            Some(d) => {
                let n = d[0].hypot(d[1]);
                let u = [d[0] / n, d[1] / n];
                let len = 1.45 * r;
                let at = |t: f64| [local[0] + u[0] * t, local[1] + u[1] * t];
                let head_len = 0.42 * len;
                let head_half = 0.45 * head_len;
                let (tail, tip) = (at(-len / 2.0), at(len / 2.0));
                let base = at(len / 2.0 - head_len);
                let nrm = [-u[1] * head_half, u[0] * head_half];
                arrow.line(tail, at(len / 2.0 - 0.6 * head_len), (r / 7.0).max(1.6));
                arrow.triangle([
                    tip,
                    [base[0] + nrm[0], base[1] + nrm[1]],
                    [base[0] - nrm[0], base[1] - nrm[1]],
                ]);
            }
            None => arrow.disk(local, (r / 8.0).max(1.0)),
        }
        arrow.composite(&mut pic, [0, 0, 0], 1.0);
        for (px, py, p) in pic.enumerate_pixels() {
            let (dx, dy) = (
                f64::from(px) + 0.5 - local[0],
                f64::from(py) + 0.5 - local[1],
            );
            if dx.hypot(dy) > r {
                continue;
            }
            let (x, y) = (
                origin[0] as i64 + i64::from(px),
                origin[1] as i64 + i64::from(py),
            );
            if x < 0 || y < 0 || x as usize >= w || y as usize >= h {
                continue;
            }
            let darkness = 255 - u32::from(p.0[0]);
            let level = ((darkness * u32::from(INK_LEVELS - 1) + 127) / 255) as u8;
            buf[y as usize * w + x as usize] = IDX_INK + level;
        }

        // Label box: white with a light grey frame, black text.
        let [bx, by, bw, bh] = self.label_box;
        for y in by..(by + bh).min(h) {
            for x in bx..(bx + bw).min(w) {
                let edge = y == by || x == bx || y + 1 == by + bh || x + 1 == bx + bw;
                buf[y * w + x] = if edge { IDX_INK + 1 } else { IDX_WHITE };
            }
        }
        let s = self.font_scale as usize;
        let text = Self::label(frame, self.total);
        let (tx, ty) = (bx + 3 * s, by + 3 * s);
        for (k, c) in text.chars().enumerate() {
            let gx = tx + k * font::GLYPH_ADVANCE as usize * s;
            for (row, bits) in font::glyph(c).into_iter().enumerate() {
                for col in 0..font::GLYPH_WIDTH as usize {
                    if bits & (1 << (4 - col)) == 0 {
                        continue;
                    }
                    for yy in ty + row * s..ty + (row + 1) * s {
                        for xx in gx + col * s..gx + (col + 1) * s {
                            if xx < w && yy < h {
                                buf[yy * w + xx] = IDX_BLACK;
                            }
                        }
                    }
                }
            }
        }
    }
}

/// A palette of at most `k` colours for `pixels` by median cut on the exact colours,
/// weighted by pixel count (boxes with the largest `range · √count` are split first).
fn median_cut(pixels: &[[u8; 3]], k: usize) -> Vec<[u8; 3]> {
    let mut hist: HashMap<[u8; 3], u32> = HashMap::new();
    for p in pixels {
        *hist.entry(*p).or_insert(0) += 1;
    }
    let mut colours: Vec<([u8; 3], u32)> = hist.into_iter().collect();
    colours.sort_unstable();
    if colours.len() <= k {
        return colours.into_iter().map(|(c, _)| c).collect();
    }
    let stats = |b: &[([u8; 3], u32)]| -> (usize, u8, f64) {
        let mut lo = [255u8; 3];
        let mut hi = [0u8; 3];
        let mut count = 0u64;
        for (c, n) in b {
            for ch in 0..3 {
                lo[ch] = lo[ch].min(c[ch]);
                hi[ch] = hi[ch].max(c[ch]);
            }
            count += u64::from(*n);
        }
        let ranges = [0, 1, 2].map(|ch| hi[ch] - lo[ch]);
        let ch = (0..3).max_by_key(|&ch| ranges[ch]).unwrap_or(0);
        (ch, ranges[ch], (count as f64).sqrt())
    };
    let mut boxes = Vec::with_capacity(k);
    boxes.push(0..colours.len());
    while boxes.len() < k {
        let best = boxes
            .iter()
            .enumerate()
            .filter(|(_, b)| b.len() > 1)
            .map(|(i, b)| {
                let (_, range, weight) = stats(&colours[b.clone()]);
                (i, f64::from(range) * weight)
            })
            .filter(|&(_, score)| score > 0.0)
            .max_by(|a, b| a.1.total_cmp(&b.1));
        let Some((i, _)) = best else { break };
        let b = boxes.swap_remove(i);
        let slice = &mut colours[b.clone()];
        let (ch, _, _) = stats(slice);
        slice.sort_unstable_by_key(|(c, _)| c[ch]);
        let half: u64 = slice.iter().map(|(_, n)| u64::from(*n)).sum::<u64>() / 2;
        let mut acc = 0u64;
        let mut cut = 1;
        for (j, (_, n)) in slice.iter().enumerate() {
            acc += u64::from(*n);
            if acc >= half {
                cut = j + 1;
                break;
            }
        }
        let cut = cut.clamp(1, slice.len() - 1);
        boxes.push(b.start..b.start + cut);
        boxes.push(b.start + cut..b.end);
    }
    boxes
        .into_iter()
        .map(|b| {
            let mut sum = [0u64; 3];
            let mut count = 0u64;
            for (c, n) in &colours[b] {
                for ch in 0..3 {
                    sum[ch] += u64::from(c[ch]) * u64::from(*n);
                }
                count += u64::from(*n);
            }
            sum.map(|s| ((s + count / 2) / count.max(1)) as u8)
        })
        .collect()
}

/// Index of the nearest palette entry (squared RGB distance) for every pixel.
fn map_to_palette(pixels: &[[u8; 3]], palette: &[[u8; 3]]) -> Vec<u8> {
    let mut cache: HashMap<[u8; 3], u8> = HashMap::new();
    pixels
        .iter()
        .map(|p| {
            *cache.entry(*p).or_insert_with(|| {
                let dist = |q: &[u8; 3]| -> i32 {
                    (0..3)
                        .map(|ch| (i32::from(p[ch]) - i32::from(q[ch])).pow(2))
                        .sum()
                };
                palette
                    .iter()
                    .enumerate()
                    .min_by_key(|(_, q)| dist(q))
                    .map_or(0, |(i, _)| i as u8)
            })
        })
        .collect()
}

#[cfg(test)]
mod tests;
