//! Anti-aliased drawing by coverage masks.
//!
//! Shapes are accumulated into a [`Layer`] (per-pixel coverage in `[0, 1]`, combined
//! with `max` so touching shapes do not double-blend at joints) which is then
//! composited onto the image with one colour and opacity.

use image::RgbImage;

/// A coverage mask the size of the image.
pub(crate) struct Layer {
    width: usize,
    height: usize,
    cov: Vec<f32>,
    /// Extra radius (pixels) added to every shape, for drawing halos.
    grow: f64,
}

impl Layer {
    pub(crate) fn new(width: u32, height: u32) -> Self {
        let (width, height) = (width as usize, height as usize);
        Self {
            width,
            height,
            cov: vec![0.0; width * height],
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

    /// Calls `coverage(px, py)` (pixel centre coordinates) for every pixel of the
    /// bounding box `[x0, x1] × [y0, y1]` (clipped) and keeps the maximum.
    fn paint(&mut self, bbox: [f64; 4], coverage: impl Fn(f64, f64) -> f64) {
        let g = self.grow;
        let [x0, y0, x1, y1] = [bbox[0] - g, bbox[1] - g, bbox[2] + g, bbox[3] + g];
        if !(x0 <= x1 && y0 <= y1) || x1 < 0.0 || y1 < 0.0 || self.cov.is_empty() {
            return;
        }
        let xs = x0.floor().max(0.0) as usize;
        let ys = y0.floor().max(0.0) as usize;
        let xe = (x1.ceil() as usize).min(self.width - 1);
        let ye = (y1.ceil() as usize).min(self.height - 1);
        for y in ys..=ye {
            for x in xs..=xe {
                let c = (coverage(x as f64 + 0.5, y as f64 + 0.5) + g).clamp(0.0, 1.0) as f32;
                let slot = &mut self.cov[y * self.width + x];
                if c > *slot {
                    *slot = c;
                }
            }
        }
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
        self.paint(bbox, |x, y| r + 0.5 - segment_distance([x, y], a, b));
    }

    /// A filled disk.
    pub(crate) fn disk(&mut self, c: [f64; 2], radius: f64) {
        let pad = radius + 1.0;
        let bbox = [c[0] - pad, c[1] - pad, c[0] + pad, c[1] + pad];
        self.paint(bbox, |x, y| radius + 0.5 - (x - c[0]).hypot(y - c[1]));
    }

    /// A circle outline of the given stroke width, centred on `radius`.
    pub(crate) fn ring(&mut self, c: [f64; 2], radius: f64, width: f64) {
        let pad = radius + width + 1.0;
        let bbox = [c[0] - pad, c[1] - pad, c[0] + pad, c[1] + pad];
        self.paint(bbox, |x, y| {
            width / 2.0 + 0.5 - ((x - c[0]).hypot(y - c[1]) - radius).abs()
        });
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
        self.paint(bbox, |x, y| {
            // Signed distance to the convex polygon, approximated by the max over edges.
            let mut d = f64::NEG_INFINITY;
            for i in 0..3 {
                let (a, b) = (p[i], p[(i + 1) % 3]);
                let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                let len = ex.hypot(ey);
                // Outward normal for counter-clockwise (in y-down coordinates) order.
                let dist = ((x - a[0]) * ey - (y - a[1]) * ex) / len;
                d = d.max(dist);
            }
            0.5 - d
        });
    }

    /// Blends `colour` onto `img` with opacity `alpha × coverage`.
    pub(crate) fn composite(&self, img: &mut RgbImage, colour: [u8; 3], alpha: f64) {
        for (i, &c) in self.cov.iter().enumerate() {
            if c <= 0.0 {
                continue;
            }
            let a = f64::from(c) * alpha;
            let (x, y) = ((i % self.width) as u32, (i / self.width) as u32);
            let px = img.get_pixel_mut(x, y);
            for (channel, &target) in px.0.iter_mut().zip(&colour) {
                let v = f64::from(*channel) * (1.0 - a) + f64::from(target) * a;
                *channel = v.round() as u8;
            }
        }
    }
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
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_cover_expected_pixels() {
        let mut l = Layer::new(20, 20);
        l.line([2.0, 10.5], [18.0, 10.5], 1.0);
        assert!(l.cov[10 * 20 + 10] > 0.99);
        assert_eq!(l.cov[2 * 20 + 10], 0.0);

        let mut d = Layer::new(20, 20);
        d.disk([10.0, 10.0], 3.0);
        assert!(d.cov[10 * 20 + 10] > 0.99);
        assert_eq!(d.cov[0], 0.0);

        let mut r = Layer::new(20, 20);
        r.ring([10.5, 10.5], 5.0, 1.0);
        assert_eq!(r.cov[10 * 20 + 10], 0.0);
        assert!(r.cov[10 * 20 + 15] > 0.5);

        for order in [
            [[2.0, 2.0], [12.0, 2.0], [2.0, 12.0]],
            [[2.0, 2.0], [2.0, 12.0], [12.0, 2.0]],
        ] {
            let mut t = Layer::new(20, 20);
            t.triangle(order);
            assert!(t.cov[4 * 20 + 4] > 0.99);
            assert_eq!(t.cov[15 * 20 + 15], 0.0);
        }
    }
}
