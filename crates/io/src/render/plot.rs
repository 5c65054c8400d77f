//! A line plot of the fraction of robots that reached the target, per step.

use image::{Rgb, RgbImage};

use super::draw::Layer;
use super::font::{draw_text, text_height, text_width};
use crate::IoError;

/// One curve: label, value per step (0..=1), optional band (low, high per step) drawn as
/// a translucent fill.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Value at steps `0, 1, …` (a fraction in `[0, 1]`, clamped); NaN = no value (the
    /// line is interrupted).
    pub values: Vec<f64>,
    /// Optional `(low, high)` per step, each as long as `values`; steps where either is
    /// NaN are left open.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// Colours of the series in order (matplotlib's "tab10"); repeated after ten.
pub const SERIES_COLOURS: [[u8; 3]; 10] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
    [188, 189, 34],
    [23, 190, 207],
];

const BACKGROUND: [u8; 3] = [255, 255, 255];
const GRID: [u8; 3] = [232, 232, 232];
const AXIS: [u8; 3] = [70, 70, 70];
const TEXT: [u8; 3] = [25, 25, 25];
const LEGEND_FRAME: [u8; 3] = [190, 190, 190];
const BAND_ALPHA: f64 = 0.25;
const LINE_WIDTH: f64 = 2.0;

/// Draws the reached fraction of each series over the steps.
///
/// White background; a light grid; y from 0 % to 100 % (ticks every 25 %), x over the
/// steps `0..=longest − 1` with about five round ticks; one [`SERIES_COLOURS`] colour per
/// series, 2-px anti-aliased lines over its band (25 % opacity); a legend box in the
/// place (corners preferred) that hides the fewest points; `title` on top and `x_label` below. Text sizes
/// grow with the picture (font scale 2 from 360 px on the shorter side).
///
/// Errors ([`IoError::Plot`]) if `series` is empty, a band's length differs from its
/// values', or the size is below 160×120 or above 5000×5000.
pub fn render_reach_plot(
    title: &str,
    x_label: &str,
    series: &[Series],
    width: u32,
    height: u32,
) -> Result<RgbImage, IoError> {
    let fail = |reason: String| Err(IoError::Plot { reason });
    if series.is_empty() {
        return fail("there are no series to plot".into());
    }
    if !(160..=5_000).contains(&width) || !(120..=5_000).contains(&height) {
        return fail(format!(
            "the picture must be 160×120 to 5000×5000 pixels, not {width}×{height}"
        ));
    }
    for s in series {
        let Some((lo, hi)) = &s.band else { continue };
        if lo.len() != s.values.len() || hi.len() != s.values.len() {
            return fail(format!(
                "series '{}' has {} values but its band has {} low and {} high values",
                s.label,
                s.values.len(),
                lo.len(),
                hi.len()
            ));
        }
    }

    let fs = if width.min(height) >= 360 { 2 } else { 1 };
    let th = text_height(fs) as i32;
    let cap = 7 * fs as i32; // height of capitals and digits
    let pad = 6 * fs as i32;
    let tick = 3 * fs as i32;
    let (w, h) = (width as i32, height as i32);

    let y_labels = ["0 %", "25 %", "50 %", "75 %", "100 %"];
    let y_label_w = y_labels
        .iter()
        .map(|t| text_width(t, fs))
        .max()
        .unwrap_or(0) as i32;
    let top = if title.is_empty() { pad } else { 2 * pad + th };
    let left = pad + y_label_w + tick + 2 * fs as i32;
    let bottom_margin = tick + 2 * fs as i32 + th + if x_label.is_empty() { 0 } else { pad + th };
    let bottom = h - bottom_margin - pad; // frame bottom, before the legend is placed
    let right = w - 2 * pad;
    if right - left < 40 || bottom - top < 30 {
        return fail(format!(
            "{width}×{height} pixels leave no room for the plot"
        ));
    }
    let steps = series.iter().map(|s| s.values.len()).max().unwrap_or(0);
    let x_max = steps.saturating_sub(1).max(1) as f64;

    // The legend goes inside the frame where it hides no curve, else to the right of
    // the frame when that leaves the plot most of its width, else where it hides least.
    let legend = legend_size(series, fs);
    let inside = Axes::new([left, top, right, bottom], x_max);
    let mut best = place_legend(series, &inside, fs, legend);
    let mut axes = inside;
    if best.is_none_or(|(_, hidden)| hidden > 0) {
        let narrower = right - legend[0] - 3 * pad;
        let lower = bottom - legend[1] - pad;
        if narrower - left >= (right - left) * 3 / 5 {
            axes = Axes::new([left, top, narrower, bottom], x_max);
            best = Some(([narrower + 2 * pad, top], 0));
        } else if lower - top >= (bottom - top) * 3 / 5 && legend[0] <= w - 2 * pad {
            // Below the axis label, centred under the frame.
            axes = Axes::new([left, top, right, lower], x_max);
            let x = ((left + right - legend[0]) / 2).clamp(pad, w - pad - legend[0]);
            best = Some(([x, h - pad - legend[1]], 0));
        }
    }
    let [px0, py0, px1, py1] = axes.frame;
    let to_x = |t: f64| axes.to_x(t);
    let to_y = |v: f64| axes.to_y(v);
    let from_x = |x: f64| axes.step_at(x);

    let mut img = RgbImage::from_pixel(width, height, Rgb(BACKGROUND));

    // Grid and ticks.
    let x_ticks = nice_ticks(x_max);
    let y_ticks = [0.0, 0.25, 0.5, 0.75, 1.0];
    for &t in &x_ticks {
        let x = to_x(t).floor() as i32;
        vline(&mut img, x, py0 + 1, py1 - 1, GRID);
    }
    for &v in &y_ticks {
        let y = to_y(v).floor() as i32;
        hline(&mut img, px0 + 1, px1 - 1, y, GRID);
    }

    // Bands, then lines.
    for (k, s) in series.iter().enumerate() {
        if let Some((lo, hi)) = &s.band {
            let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
            fill_band(&mut img, lo, hi, [px0 + 1, px1 - 1], &to_y, &from_x, colour);
        }
    }
    for (k, s) in series.iter().enumerate() {
        let mut layer = Layer::new(width, height);
        let mut prev: Option<[f64; 2]> = None;
        for (i, &v) in s.values.iter().enumerate() {
            if !v.is_finite() {
                prev = None;
                continue;
            }
            let p = [to_x(i as f64), to_y(v)];
            match prev {
                Some(a) => layer.line(a, p, LINE_WIDTH),
                // An isolated point still shows as a dot.
                None if s.values.get(i + 1).is_none_or(|n| !n.is_finite()) => {
                    layer.disk(p, LINE_WIDTH / 2.0);
                }
                None => {}
            }
            prev = Some(p);
        }
        layer.composite(&mut img, SERIES_COLOURS[k % SERIES_COLOURS.len()], 1.0);
    }

    // Frame, ticks and tick labels.
    hline(&mut img, px0, px1, py0, AXIS);
    hline(&mut img, px0, px1, py1, AXIS);
    vline(&mut img, px0, py0, py1, AXIS);
    vline(&mut img, px1, py0, py1, AXIS);
    for &t in &x_ticks {
        let x = to_x(t).floor() as i32;
        vline(&mut img, x, py1 + 1, py1 + tick, AXIS);
        let label = format_step(t);
        let lw = text_width(&label, fs) as i32;
        draw_text(
            &mut img,
            x - lw / 2,
            py1 + tick + 2 * fs as i32,
            &label,
            TEXT,
            fs,
        );
    }
    for (&v, label) in y_ticks.iter().zip(y_labels) {
        let y = to_y(v).floor() as i32;
        hline(&mut img, px0 - tick, px0 - 1, y, AXIS);
        let lw = text_width(label, fs) as i32;
        draw_text(
            &mut img,
            px0 - tick - 2 * fs as i32 - lw,
            y - cap / 2,
            label,
            TEXT,
            fs,
        );
    }
    if !x_label.is_empty() {
        let lw = text_width(x_label, fs) as i32;
        let y = py1 + tick + 2 * fs as i32 + th + pad;
        draw_text(&mut img, (px0 + px1) / 2 - lw / 2, y, x_label, TEXT, fs);
    }
    if !title.is_empty() {
        let lw = text_width(title, fs) as i32 + 1;
        let x = (px0 + px1) / 2 - lw / 2;
        // Bold: drawn twice, one pixel apart.
        draw_text(&mut img, x, pad, title, TEXT, fs);
        draw_text(&mut img, x + 1, pad, title, TEXT, fs);
    }

    if let Some((at, _)) = best {
        draw_legend(&mut img, series, fs, at, legend);
    }
    Ok(img)
}

/// Round tick positions from 0 to `max` (inclusive), about five of them, integer steps.
fn nice_ticks(max: f64) -> Vec<f64> {
    let mag = 10f64.powf((max / 5.0).log10().floor());
    // Candidates 1, 2, 2.5, 5 × 10^k around the magnitude; integers only. The one
    // whose number of intervals is closest to five (in ratio) wins.
    let step = [0.1, 1.0, 10.0]
        .iter()
        .flat_map(|m| [1.0, 2.0, 2.5, 5.0].map(|f| f * m * mag))
        .filter(|&s| s >= 1.0 && s.fract() == 0.0)
        .min_by(|a, b| {
            let score = |s: f64| (max / s / 5.0).ln().abs();
            score(*a).total_cmp(&score(*b))
        })
        .unwrap_or(1.0);
    let n = (max / step + 1e-9).floor() as usize;
    (0..=n).map(|k| k as f64 * step).collect()
}

/// A step count for a tick label: `1500`, `25k` for multiples of 1000 from 10 000 on.
fn format_step(t: f64) -> String {
    let n = t.round() as u64;
    if n >= 10_000 && n % 1000 == 0 {
        format!("{}k", n / 1000)
    } else {
        n.to_string()
    }
}

fn hline(img: &mut RgbImage, x0: i32, x1: i32, y: i32, colour: [u8; 3]) {
    if y < 0 || y >= img.height() as i32 {
        return;
    }
    for x in x0.max(0)..=x1.min(img.width() as i32 - 1) {
        img.put_pixel(x as u32, y as u32, Rgb(colour));
    }
}

fn vline(img: &mut RgbImage, x: i32, y0: i32, y1: i32, colour: [u8; 3]) {
    if x < 0 || x >= img.width() as i32 {
        return;
    }
    for y in y0.max(0)..=y1.min(img.height() as i32 - 1) {
        img.put_pixel(x as u32, y as u32, Rgb(colour));
    }
}

fn blend(img: &mut RgbImage, x: u32, y: u32, colour: [u8; 3], alpha: f64) {
    let p = img.get_pixel_mut(x, y);
    for (c, &t) in p.0.iter_mut().zip(&colour) {
        *c = (f64::from(*c) * (1.0 - alpha) + f64::from(t) * alpha).round() as u8;
    }
}

/// Fills between `lo` and `hi` column by column: each pixel column spans a range of
/// steps, over which the band's extent (interpolated, NaN steps skipped) is filled with
/// vertically anti-aliased ends.
fn fill_band(
    img: &mut RgbImage,
    lo: &[f64],
    hi: &[f64],
    columns: [i32; 2],
    to_y: &impl Fn(f64) -> f64,
    from_x: &impl Fn(f64) -> f64,
    colour: [u8; 3],
) {
    let n = lo.len();
    if n == 0 {
        return;
    }
    let at = |v: &[f64], t: f64| -> f64 {
        let i = t.floor() as usize;
        if i + 1 >= n {
            return v[n - 1];
        }
        let f = t - i as f64;
        if f == 0.0 {
            v[i]
        } else {
            v[i] * (1.0 - f) + v[i + 1] * f
        }
    };
    let last = (n - 1) as f64;
    for x in columns[0]..=columns[1] {
        let (t0, t1) = (from_x(f64::from(x)), from_x(f64::from(x) + 1.0));
        if t1 < 0.0 || t0 > last {
            continue;
        }
        let (t0, t1) = (t0.max(0.0), t1.min(last));
        let mut samples = vec![t0, t1];
        samples.extend((t0.ceil() as usize..=t1.floor() as usize).map(|i| i as f64));
        let (mut top, mut bottom) = (f64::INFINITY, f64::NEG_INFINITY);
        for t in samples {
            let (l, h) = (at(lo, t), at(hi, t));
            if l.is_finite() && h.is_finite() {
                let (a, b) = (to_y(l.max(h)) - 0.5, to_y(l.min(h)) - 0.5);
                top = top.min(a);
                bottom = bottom.max(b);
            }
        }
        if top > bottom {
            continue;
        }
        // Give a degenerate band at least a hairline.
        let (top, bottom) = if bottom - top < 1.0 {
            let m = 0.5 * (top + bottom);
            (m - 0.5, m + 0.5)
        } else {
            (top, bottom)
        };
        for y in top.floor().max(0.0) as u32..(bottom.ceil() as u32).min(img.height()) {
            let cov = (bottom.min(f64::from(y) + 1.0) - top.max(f64::from(y))).clamp(0.0, 1.0);
            if cov > 0.0 {
                blend(img, x as u32, y, colour, BAND_ALPHA * cov);
            }
        }
    }
}

/// Maps data to pixel coordinates inside a plot frame.
struct Axes {
    /// The frame `[x0, y0, x1, y1]`, inclusive.
    frame: [i32; 4],
    /// Data area inside the frame, with small margins so lines at 0 and 1 stay clear.
    inner: [f64; 4],
    x_max: f64,
}

impl Axes {
    fn new(frame: [i32; 4], x_max: f64) -> Self {
        let [x0, y0, x1, y1] = frame.map(f64::from);
        let my = 0.03 * (y1 - y0);
        Self {
            frame,
            inner: [x0 + 1.5, y0 + my, x1 - 1.5, y1 - my],
            x_max,
        }
    }

    fn to_x(&self, t: f64) -> f64 {
        self.inner[0] + (self.inner[2] - self.inner[0]) * t / self.x_max + 0.5
    }

    fn to_y(&self, v: f64) -> f64 {
        self.inner[3] - (self.inner[3] - self.inner[1]) * v.clamp(0.0, 1.0) + 0.5
    }

    fn step_at(&self, x: f64) -> f64 {
        (x - 0.5 - self.inner[0]) / (self.inner[2] - self.inner[0]) * self.x_max
    }
}

const LEGEND_PAD: i32 = 4;
const LEGEND_SWATCH: i32 = 12;

/// Width and height of the legend box.
fn legend_size(series: &[Series], fs: u32) -> [i32; 2] {
    let s = fs as i32;
    let label_w = series
        .iter()
        .map(|x| text_width(&x.label, fs))
        .max()
        .unwrap_or(0) as i32;
    let row_h = text_height(fs) as i32 + 3 * s;
    [
        2 * LEGEND_PAD * s + LEGEND_SWATCH * s + 3 * s + label_w,
        2 * LEGEND_PAD * s + row_h * series.len() as i32 - 4 * s,
    ]
}

/// The place inside the frame (corners first, then a 5 × 5 grid) where the legend box
/// hides the fewest curve pixels, with that number; `None` if it does not fit.
fn place_legend(
    series: &[Series],
    axes: &Axes,
    fs: u32,
    [bw, bh]: [i32; 2],
) -> Option<([i32; 2], usize)> {
    let s = fs as i32;
    let [px0, py0, px1, py1] = axes.frame;
    let inset = 6 * s;
    let (free_w, free_h) = (px1 - px0 - 2 * inset - bw, py1 - py0 - 2 * inset - bh);
    if free_w < 0 || free_h < 0 {
        return None;
    }
    let mut places = vec![
        [px1 - inset - bw, py1 - inset - bh], // bottom right
        [px0 + inset, py0 + inset],           // top left
        [px1 - inset - bw, py0 + inset],      // top right
        [px0 + inset, py1 - inset - bh],      // bottom left
    ];
    for j in 0..5 {
        for i in 0..5 {
            places.push([px0 + inset + free_w * i / 4, py0 + inset + free_h * j / 4]);
        }
    }
    let hidden = |c: [i32; 2]| -> usize {
        let inside = |x: i32, y: i32| {
            x >= c[0] - s && x <= c[0] + bw + s && y >= c[1] - s && y <= c[1] + bh + s
        };
        let mut count = 0;
        for sr in series {
            let mut curves = vec![&sr.values];
            if let Some((lo, hi)) = &sr.band {
                curves.push(lo);
                curves.push(hi);
            }
            for v in curves {
                let mut last = None;
                for (i, y) in v.iter().enumerate() {
                    if !y.is_finite() {
                        continue;
                    }
                    let p = (axes.to_x(i as f64) as i32, axes.to_y(*y) as i32);
                    if last != Some(p) && inside(p.0, p.1) {
                        count += 1;
                    }
                    last = Some(p);
                }
            }
        }
        count
    };
    places
        .into_iter()
        .map(|c| (c, hidden(c)))
        .min_by_key(|&(_, n)| n)
}

/// The legend: a white box with a swatch (band and line) and the label per series.
fn draw_legend(img: &mut RgbImage, series: &[Series], fs: u32, at: [i32; 2], size: [i32; 2]) {
    let s = fs as i32;
    let (pad, swatch) = (LEGEND_PAD * s, LEGEND_SWATCH * s);
    let row_h = text_height(fs) as i32 + 3 * s;
    let ([bx, by], [bw, bh]) = (at, size);
    if bx < 0 || by < 0 || bx + bw > img.width() as i32 || by + bh > img.height() as i32 {
        return;
    }
    for y in by..by + bh {
        for x in bx..bx + bw {
            let edge = y == by || x == bx || y == by + bh - 1 || x == bx + bw - 1;
            let c = if edge { LEGEND_FRAME } else { BACKGROUND };
            img.put_pixel(x as u32, y as u32, Rgb(c));
        }
    }
    for (k, sr) in series.iter().enumerate() {
        let colour = SERIES_COLOURS[k % SERIES_COLOURS.len()];
        let ty = by + pad + k as i32 * row_h;
        let mid = f64::from(ty) + 3.5 * f64::from(s);
        let (sx0, sx1) = (f64::from(bx + pad), f64::from(bx + pad + swatch));
        if sr.band.is_some() {
            let half = (3 * s) as f64;
            for y in (mid - half).round() as i32..(mid + half).round() as i32 {
                for x in sx0 as i32..sx1 as i32 {
                    blend(img, x as u32, y as u32, colour, BAND_ALPHA);
                }
            }
        }
        let y = mid.round() as i32;
        for x in sx0 as i32 + 1..sx1 as i32 - 1 {
            img.put_pixel(x as u32, (y - 1) as u32, Rgb(colour));
            img.put_pixel(x as u32, y as u32, Rgb(colour));
        }
        draw_text(img, bx + pad + swatch + 3 * s, ty, &sr.label, TEXT, fs);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(label: &str, values: Vec<f64>) -> Series {
        Series {
            label: label.into(),
            values,
            band: None,
        }
    }

    /// Rows of column `x` whose pixel is exactly `colour`.
    fn rows_with(img: &RgbImage, x: u32, colour: [u8; 3]) -> Vec<u32> {
        (0..img.height())
            .filter(|&y| img.get_pixel(x, y).0 == colour)
            .collect()
    }

    #[test]
    fn size_and_curve_colour() {
        let flat = series("half", vec![0.5; 101]);
        let ramp = series("ramp", (0..=100).map(|i| f64::from(i) / 100.0).collect());
        let img = render_reach_plot("Reached", "step", &[flat, ramp], 640, 400).unwrap();
        assert_eq!(img.dimensions(), (640, 400));
        // At the middle column the ramp (at 50 % there) is drawn over the flat curve;
        // a quarter of the way in, the ramp is below the flat curve.
        assert!(!rows_with(&img, 320, SERIES_COLOURS[1]).is_empty());
        let (a, b) = (
            rows_with(&img, 160, SERIES_COLOURS[0]),
            rows_with(&img, 160, SERIES_COLOURS[1]),
        );
        assert!(!a.is_empty() && !b.is_empty());
        assert!(b[0] > a[a.len() - 1], "{a:?} {b:?}");
        // The flat curve is at the same height everywhere, on the 50 % grid line.
        assert_eq!(rows_with(&img, 100, SERIES_COLOURS[0]), a);
    }

    #[test]
    fn band_fill_differs_from_background() {
        let mut s = series("band", vec![0.5; 50]);
        s.band = Some((vec![0.2; 50], vec![0.8; 50]));
        let img = render_reach_plot("", "", &[s], 400, 300).unwrap();
        let x = 200;
        let col: Vec<[u8; 3]> = (0..300).map(|y| img.get_pixel(x, y).0).collect();
        let blue = SERIES_COLOURS[0];
        let tinted = col
            .iter()
            .filter(|c| **c != BACKGROUND && **c != GRID && **c != blue && c[2] > c[0])
            .count();
        assert!(tinted > 50, "{tinted} band pixels");
        // The tint is a 25 % blend of the colour over white (or grid).
        let expect = blue.map(|c| (255.0 * 0.75 + f64::from(c) * 0.25).round() as u8);
        assert!(col.contains(&expect));
    }

    #[test]
    fn errors() {
        assert!(matches!(
            render_reach_plot("t", "x", &[], 400, 300),
            Err(IoError::Plot { .. })
        ));
        let mut s = series("bad", vec![0.1, 0.2]);
        s.band = Some((vec![0.0], vec![0.3, 0.4]));
        let err = render_reach_plot("t", "x", &[s], 400, 300).unwrap_err();
        assert!(err.to_string().contains("'bad'"), "{err}");
        assert!(render_reach_plot("t", "x", &[series("a", vec![0.5])], 20, 20).is_err());
    }

    #[test]
    fn nan_values_are_skipped() {
        let mut v = vec![0.5; 100];
        for x in &mut v[40..60] {
            *x = f64::NAN;
        }
        let all_nan = series("none", vec![f64::NAN; 100]);
        let img = render_reach_plot("t", "x", &[series("gap", v), all_nan], 500, 300).unwrap();
        let blue = SERIES_COLOURS[0];
        let orange = SERIES_COLOURS[1];
        // Find the plot's horizontal extent from the blue line.
        let has = |x: u32, c: [u8; 3]| !rows_with(&img, x, c).is_empty();
        let xs: Vec<u32> = (0..500).filter(|&x| has(x, blue)).collect();
        let (first, last) = (xs[0], xs[xs.len() - 1]);
        let mid = (first + last) / 2;
        assert!(!has(mid, blue), "the gap is not drawn");
        assert!(has(first + 5, blue) && has(last - 5, blue));
        // The all-NaN series only appears in the legend swatch, not as a curve.
        let orange_cols = (0..500).filter(|&x| has(x, orange)).count();
        assert!(orange_cols < 40, "{orange_cols}");
    }

    #[test]
    fn ticks_are_round() {
        assert_eq!(nice_ticks(100.0), [0.0, 20.0, 40.0, 60.0, 80.0, 100.0]);
        assert_eq!(
            nice_ticks(2999.0),
            [0.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0]
        );
        assert_eq!(nice_ticks(1.0), [0.0, 1.0]);
        assert_eq!(nice_ticks(7.0).len(), 8);
        assert_eq!(nice_ticks(12.0), [0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0]);
        assert_eq!(format_step(25_000.0), "25k");
        assert_eq!(format_step(2500.0), "2500");
    }
}
