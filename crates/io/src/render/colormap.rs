//! A viridis-like perceptual colormap.

/// Control points of the colormap (viridis, sampled at ninths of the range).
const CONTROL: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 45, 123],
    [59, 82, 139],
    [44, 114, 142],
    [33, 145, 140],
    [40, 174, 128],
    [94, 201, 98],
    [173, 220, 48],
    [253, 231, 37],
];

use super::draw::round_u8;

/// Maps `t` in `[0, 1]` to an RGB colour: 0 = dark blue-violet, 1 = yellow.
///
/// Values outside `[0, 1]` are clamped; NaN maps to the low end. Linear interpolation
/// between nine viridis control points.
pub fn colormap(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let pos = t * (CONTROL.len() - 1) as f64;
    // `pos` ≥ 0: the cast is its floor.
    let i = (pos as usize).min(CONTROL.len() - 2);
    let f = pos - i as f64;
    let (a, b) = (CONTROL[i], CONTROL[i + 1]);
    std::array::from_fn(|k| round_u8(f64::from(a[k]) + (f64::from(b[k]) - f64::from(a[k])) * f))
}

/// Relative luminance (Rec. 709 weights) of an sRGB colour, for comparisons.
#[cfg(test)]
pub(crate) fn luminance(c: [u8; 3]) -> f64 {
    0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_clamping() {
        assert_eq!(colormap(0.0), CONTROL[0]);
        assert_eq!(colormap(1.0), CONTROL[8]);
        assert_eq!(colormap(-3.0), CONTROL[0]);
        assert_eq!(colormap(7.0), CONTROL[8]);
        assert_eq!(colormap(f64::NAN), CONTROL[0]);
        assert_eq!(colormap(0.5), CONTROL[4]);
    }

    #[test]
    fn luminance_increases() {
        let mut prev = -1.0;
        for i in 0..=100 {
            let l = luminance(colormap(f64::from(i) / 100.0));
            assert!(l > prev, "step {i}");
            prev = l;
        }
        // Low end is bluish: blue dominates red and green.
        let low = colormap(0.05);
        assert!(low[2] > low[0] && low[2] > low[1]);
    }
}
