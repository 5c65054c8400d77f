//! Anti-aliased drawing by coverage masks.
//!
//! Shapes are collected into a [`Layer`] and rasterised when it is composited onto the
//! image with one colour and opacity: per-pixel coverage in `[0, 1]`, combined with
//! `max` so touching shapes do not double-blend at joints. The image is rasterised in
//! bands of rows in parallel, each band visiting only the shapes that reach into it,
//! so a layer costs its shapes' area, not the picture's.

use image::RgbImage;
use rayon::prelude::*;

/// Rows per band of the parallel rasterisation.
const BAND_ROWS: usize = 16;

/// A set of shapes to be drawn in one colour.
pub(crate) struct Layer {
    width: usize,
    height: usize,
    shapes: Vec<Placed>,
    /// Extra radius (pixels) added to every shape, for drawing halos.
    grow: f64,
}

/// A shape and the pixels it may cover (inclusive, clipped to the layer).
struct Placed {
    shape: Shape,
    xs: usize,
    ys: usize,
    xe: usize,
    ye: usize,
}

impl Placed {
    /// The columns of row `y` that the shape may cover when grown by `grow`: all of
    /// its box, or for a line only those near the part of the segment level with the
    /// row (a long slanted line covers a thin band of its box). A superset of the
    /// pixels of positive coverage, with a pixel to spare on every side; empty when
    /// the start is past the end.
    fn columns(&self, y: usize, grow: f64) -> (usize, usize) {
        let Shape::Line { a, b, r } = self.shape else {
            return (self.xs, self.xe);
        };
        // A pixel is covered when its centre is within `reach` of the segment, so
        // the segment point nearest to it lies within `reach` along both axes.
        let reach = r + 0.5 + grow + 1.0;
        let yc = y as f64 + 0.5;
        let (lo, hi) = if a[1] == b[1] {
            if (a[1] - yc).abs() >= reach {
                return (1, 0);
            }
            (a[0].min(b[0]), a[0].max(b[0]))
        } else {
            let t = |py: f64| ((py - a[1]) / (b[1] - a[1])).clamp(0.0, 1.0);
            let (t0, t1) = (t(yc - reach), t(yc + reach));
            let (x0, x1) = (a[0] + t0 * (b[0] - a[0]), a[0] + t1 * (b[0] - a[0]));
            (x0.min(x1), x0.max(x1))
        };
        let first = (lo - reach - 0.5).floor();
        let last = (hi + reach - 0.5).ceil();
        if last < self.xs as f64 {
            return (1, 0);
        }
        let xs = if first > self.xs as f64 {
            first as usize
        } else {
            self.xs
        };
        let xe = if last < self.xe as f64 {
            last as usize
        } else {
            self.xe
        };
        (xs, xe)
    }
}

enum Shape {
    /// A segment of half-width `r` with round caps.
    Line {
        a: [f64; 2],
        b: [f64; 2],
        r: f64,
    },
    Disk {
        c: [f64; 2],
        radius: f64,
    },
    /// A circle outline of stroke `width` centred on `radius`.
    Ring {
        c: [f64; 2],
        radius: f64,
        width: f64,
    },
    /// A convex triangle as its three edges: a point on each and its outward unit normal.
    Triangle {
        edges: [([f64; 2], [f64; 2]); 3],
    },
}

impl Shape {
    /// Coverage before growing and clamping: at least 1 inside, ≤ 0 more than half a
    /// pixel outside, linear in between.
    fn coverage(&self, x: f64, y: f64) -> f64 {
        match *self {
            Shape::Line { a, b, r } => r + 0.5 - segment_distance([x, y], a, b),
            Shape::Disk { c, radius } => radius + 0.5 - length(x - c[0], y - c[1]),
            Shape::Ring { c, radius, width } => {
                width / 2.0 + 0.5 - (length(x - c[0], y - c[1]) - radius).abs()
            }
            Shape::Triangle { edges } => {
                // Signed distance to the convex polygon, approximated by the max over edges.
                let d = edges
                    .iter()
                    .map(|(a, n)| (x - a[0]) * n[0] + (y - a[1]) * n[1])
                    .fold(f64::NEG_INFINITY, f64::max);
                0.5 - d
            }
        }
    }
}

impl Layer {
    pub(crate) fn new(width: u32, height: u32) -> Self {
        Self {
            width: width as usize,
            height: height as usize,
            shapes: Vec::new(),
            grow: 0.0,
        }
    }

    /// A layer whose shapes are all `grow` pixels fatter (an outline/halo layer).
    pub(crate) fn grown(width: u32, height: u32, grow: f64) -> Self {
        Self {
            grow,
            ..Self::new(width, height)
        }
    }

    /// Adds `shape`, which covers nothing outside `bbox` = `[x0, y0, x1, y1]` (pixel
    /// coordinates, before growing).
    fn add(&mut self, bbox: [f64; 4], shape: Shape) {
        let g = self.grow;
        let [x0, y0, x1, y1] = [bbox[0] - g, bbox[1] - g, bbox[2] + g, bbox[3] + g];
        if !(x0 <= x1 && y0 <= y1) || x1 < 0.0 || y1 < 0.0 || self.width == 0 || self.height == 0 {
            return;
        }
        let xs = x0.floor().max(0.0) as usize;
        let ys = y0.floor().max(0.0) as usize;
        let xe = (x1.ceil() as usize).min(self.width - 1);
        let ye = (y1.ceil() as usize).min(self.height - 1);
        if xs > xe || ys > ye {
            return;
        }
        self.shapes.push(Placed {
            shape,
            xs,
            ys,
            xe,
            ye,
        });
    }

    /// A line from `a` to `b` of the given width (pixels), with round caps.
    pub(crate) fn line(&mut self, a: [f64; 2], b: [f64; 2], width: f64) {
        let r = width / 2.0;
        let pad = r + 1.0;
        let bbox = [
            a[0].min(b[0]) - pad,
            a[1].min(b[1]) - pad,
            a[0].max(b[0]) + pad,
            a[1].max(b[1]) + pad,
        ];
        self.add(bbox, Shape::Line { a, b, r });
    }

    /// A filled disk.
    pub(crate) fn disk(&mut self, c: [f64; 2], radius: f64) {
        let pad = radius + 1.0;
        let bbox = [c[0] - pad, c[1] - pad, c[0] + pad, c[1] + pad];
        self.add(bbox, Shape::Disk { c, radius });
    }

    /// A circle outline of the given stroke width, centred on `radius`.
    pub(crate) fn ring(&mut self, c: [f64; 2], radius: f64, width: f64) {
        let pad = radius + width + 1.0;
        let bbox = [c[0] - pad, c[1] - pad, c[0] + pad, c[1] + pad];
        self.add(bbox, Shape::Ring { c, radius, width });
    }

    /// A filled triangle.
    pub(crate) fn triangle(&mut self, p: [[f64; 2]; 3]) {
        // Orient counter-clockwise in image coordinates so inside distances are negative.
        let area =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
        if area.abs() < 1e-12 {
            return;
        }
        let p = if area > 0.0 { p } else { [p[0], p[2], p[1]] };
        let bbox = [
            p.iter().map(|q| q[0]).fold(f64::INFINITY, f64::min) - 1.0,
            p.iter().map(|q| q[1]).fold(f64::INFINITY, f64::min) - 1.0,
            p.iter().map(|q| q[0]).fold(f64::NEG_INFINITY, f64::max) + 1.0,
            p.iter().map(|q| q[1]).fold(f64::NEG_INFINITY, f64::max) + 1.0,
        ];
        // Outward normals for counter-clockwise (in y-down coordinates) order.
        let edges = std::array::from_fn(|i| {
            let (a, b) = (p[i], p[(i + 1) % 3]);
            let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
            let len = length(ex, ey);
            (a, [ey / len, -ex / len])
        });
        self.add(bbox, Shape::Triangle { edges });
    }

    /// The coverage of rows `y0..y0 + rows` (row-major, `width` per row) by the shapes
    /// listed in `which`.
    fn rasterise(&self, y0: usize, rows: usize, which: &[u32]) -> Vec<f32> {
        let mut cov = vec![0.0_f32; rows * self.width];
        let g = self.grow;
        for &k in which {
            let p = &self.shapes[k as usize];
            for y in p.ys.max(y0)..=p.ye.min(y0 + rows - 1) {
                let row = &mut cov[(y - y0) * self.width..][..self.width];
                let (xs, xe) = p.columns(y, g);
                for x in xs..=xe {
                    let c = (p.shape.coverage(x as f64 + 0.5, y as f64 + 0.5) + g).clamp(0.0, 1.0)
                        as f32;
                    if c > row[x] {
                        row[x] = c;
                    }
                }
            }
        }
        cov
    }

    /// For each band of [`BAND_ROWS`] rows, the shapes that reach into it.
    fn shapes_by_band(&self) -> Vec<Vec<u32>> {
        let mut bands = vec![Vec::new(); self.height.div_ceil(BAND_ROWS)];
        for (k, p) in self.shapes.iter().enumerate() {
            for band in &mut bands[p.ys / BAND_ROWS..=p.ye / BAND_ROWS] {
                band.push(k as u32);
            }
        }
        bands
    }

    /// Blends `colour` onto `img` with opacity `alpha × coverage`.
    pub(crate) fn composite(&self, img: &mut RgbImage, colour: [u8; 3], alpha: f64) {
        if self.shapes.is_empty() {
            return;
        }
        debug_assert_eq!(
            (img.width() as usize, img.height() as usize),
            (self.width, self.height)
        );
        let bands = self.shapes_by_band();
        let buf: &mut [u8] = img;
        buf.par_chunks_mut(3 * self.width * BAND_ROWS)
            .zip(bands.par_iter())
            .enumerate()
            .for_each(|(b, (pixels, which))| {
                if which.is_empty() {
                    return;
                }
                let rows = pixels.len() / (3 * self.width);
                let cov = self.rasterise(b * BAND_ROWS, rows, which);
                for (px, &c) in pixels.chunks_exact_mut(3).zip(&cov) {
                    if c <= 0.0 {
                        continue;
                    }
                    let a = f64::from(c) * alpha;
                    for (channel, &target) in px.iter_mut().zip(&colour) {
                        let v = f64::from(*channel) * (1.0 - a) + f64::from(target) * a;
                        *channel = round_u8(v);
                    }
                }
            });
    }

    /// The coverage of the whole layer, row-major.
    #[cfg(test)]
    fn coverage_map(&self) -> Vec<f32> {
        let all: Vec<u32> = (0..self.shapes.len() as u32).collect();
        self.rasterise(0, self.height, &all)
    }
}

/// `v.round() as u8` for a channel value `v` (rounding half away from zero, NaN and
/// below 0 to 0, above 255 to 255), without the library call that `f64::round` is on
/// processors without SSE4.1: the picture's loops round several values per pixel.
#[inline]
pub(crate) fn round_u8(v: f64) -> u8 {
    if v.is_nan() || v <= 0.0 {
        return 0;
    }
    if v >= 255.0 {
        return 255;
    }
    // 0 < v < 255: the cast truncates, and the fraction is exact.
    let i = v as u8;
    i + u8::from(v - f64::from(i) >= 0.5)
}

/// The length of `(x, y)`. A plain square root: the drawing needs neither the overflow
/// protection nor the last bit of `f64::hypot`, which costs several times more per pixel.
fn length(x: f64, y: f64) -> f64 {
    (x * x + y * y).sqrt()
}

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    length(p[0] - a[0] - t * dx, p[1] - a[1] - t * dy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_cover_expected_pixels() {
        let mut l = Layer::new(20, 20);
        l.line([2.0, 10.5], [18.0, 10.5], 1.0);
        assert!(l.coverage_map()[10 * 20 + 10] > 0.99);
        assert_eq!(l.coverage_map()[2 * 20 + 10], 0.0);

        let mut d = Layer::new(20, 20);
        d.disk([10.0, 10.0], 3.0);
        assert!(d.coverage_map()[10 * 20 + 10] > 0.99);
        assert_eq!(d.coverage_map()[0], 0.0);

        let mut r = Layer::new(20, 20);
        r.ring([10.5, 10.5], 5.0, 1.0);
        assert_eq!(r.coverage_map()[10 * 20 + 10], 0.0);
        assert!(r.coverage_map()[10 * 20 + 15] > 0.5);

        for order in [
            [[2.0, 2.0], [12.0, 2.0], [2.0, 12.0]],
            [[2.0, 2.0], [2.0, 12.0], [12.0, 2.0]],
        ] {
            let mut t = Layer::new(20, 20);
            t.triangle(order);
            assert!(t.coverage_map()[4 * 20 + 4] > 0.99);
            assert_eq!(t.coverage_map()[15 * 20 + 15], 0.0);
        }
    }

    #[test]
    fn channel_rounding_is_the_library_rounding() {
        let mut values = vec![f64::NAN, -1.0, -0.5, -0.0, 0.0, 254.5, 255.0, 255.4, 300.0];
        for k in 0..=255 * 64 {
            let v = f64::from(k) / 64.0;
            values.extend([
                v,
                v.next_up(),
                v.next_down(),
                v + 0.5,
                (v + 0.5).next_down(),
            ]);
        }
        for v in values {
            assert_eq!(round_u8(v), v.round() as u8, "{v:e}");
        }
    }

    /// Only the columns near a line's segment are visited, and no covered pixel is
    /// missed: the coverage equals that of every pixel of the box, for lines of every
    /// slant, width and halo.
    #[test]
    fn lines_cover_the_same_pixels_as_their_whole_box() {
        for grow in [0.0, 1.0, 2.5] {
            let mut l = Layer::grown(64, 48, grow);
            for k in 0..24 {
                let angle = f64::from(k) * 0.27;
                let c = [10.0 + 1.7 * f64::from(k), 8.0 + 1.3 * f64::from(k)];
                let d = [9.0 * angle.cos(), 9.0 * angle.sin()];
                let width = 0.5 + 0.2 * f64::from(k % 5);
                l.line(
                    [c[0] - d[0], c[1] - d[1]],
                    [c[0] + d[0], c[1] + d[1]],
                    width,
                );
            }
            l.line([3.0, 40.2], [60.0, 40.2], 1.0);
            l.line([30.5, -4.0], [30.5, 60.0], 1.3);
            let g = l.grow;
            let mut whole = vec![0.0_f32; 64 * 48];
            for p in &l.shapes {
                for y in p.ys..=p.ye {
                    for x in p.xs..=p.xe {
                        let c = (p.shape.coverage(x as f64 + 0.5, y as f64 + 0.5) + g)
                            .clamp(0.0, 1.0) as f32;
                        let px = &mut whole[y * 64 + x];
                        *px = px.max(c);
                    }
                }
            }
            let banded = l.coverage_map();
            assert!(banded.iter().filter(|&&c| c > 0.0).count() > 300);
            assert_eq!(banded, whole, "halo {grow}");
        }
    }

    /// Rasterising band by band gives exactly the picture of one pass over the whole
    /// layer, for shapes that cross band boundaries and the image edge.
    #[test]
    fn bands_blend_like_one_pass() {
        let (w, h) = (37_u32, 3 * BAND_ROWS as u32 + 5);
        let mut l = Layer::grown(w, h, 0.7);
        l.line([1.0, 2.0], [30.0, h as f64 - 3.0], 1.4);
        l.disk([18.0, BAND_ROWS as f64], 5.5);
        l.ring([36.0, 2.0 * BAND_ROWS as f64 + 0.5], 7.0, 1.5);
        l.triangle([[3.0, 40.0], [20.0, 60.0], [-4.0, 52.0]]);
        let base = RgbImage::from_fn(w, h, |x, y| image::Rgb([(7 * x) as u8, (5 * y) as u8, 99]));
        let mut banded = base.clone();
        l.composite(&mut banded, [250, 10, 40], 0.8);
        let cov = l.coverage_map();
        let mut expected = base;
        for (i, px) in expected.pixels_mut().enumerate() {
            if cov[i] > 0.0 {
                let a = f64::from(cov[i]) * 0.8;
                for (ch, t) in px.0.iter_mut().zip([250_u8, 10, 40]) {
                    *ch = (f64::from(*ch) * (1.0 - a) + f64::from(t) * a).round() as u8;
                }
            }
        }
        assert!(cov.iter().filter(|&&c| c > 0.0).count() > 200);
        assert_eq!(banded, expected);
    }
}
