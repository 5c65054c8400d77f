use super::*;
use crate::render::colormap::luminance;

/// A `w × h` field: a round obstacle, a walled-off unreachable pocket in the top-left
/// corner, φ = distance to the target, direction = −∇φ.
struct Synthetic {
    w: usize,
    h: usize,
    free: Vec<bool>,
    phi: Vec<f64>,
    dir: Vec<[f64; 2]>,
    target: [f64; 2],
}

impl Synthetic {
    fn new(w: usize, h: usize) -> Self {
        let target = [w as f64 * 0.8, h as f64 * 0.5];
        let (cx, cy, r) = (w as f64 * 0.4, h as f64 * 0.5, h as f64 * 0.2);
        let mut free = vec![true; w * h];
        let mut phi = vec![f64::NAN; w * h];
        let mut dir = vec![[f64::NAN; 2]; w * h];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let (fx, fy) = (x as f64, y as f64);
                let pocket_wall = (x == 3 && y <= 3) || (y == 3 && x <= 3);
                if (fx - cx).hypot(fy - cy) < r || pocket_wall {
                    free[i] = false;
                    continue;
                }
                if x < 3 && y < 3 {
                    continue; // unreachable pocket: free, φ = NaN
                }
                let (dx, dy) = (fx - target[0], fy - target[1]);
                let d = dx.hypot(dy);
                phi[i] = d;
                dir[i] = if d > 0.0 {
                    [-dx / d, -dy / d]
                } else {
                    [0.0, 0.0]
                };
            }
        }
        Self {
            w,
            h,
            free,
            phi,
            dir,
            target,
        }
    }

    fn view(&self) -> FieldView<'_> {
        FieldView {
            width: self.w,
            height: self.h,
            stride: self.w,
            offset: 0,
            free: &self.free,
            phi: &self.phi,
            direction: &self.dir,
            target: self.target,
            target_radius: 2.0,
        }
    }
}

#[test]
fn output_size_and_auto_options() {
    let f = Synthetic::new(40, 30);
    for scale in [1, 3] {
        let opts = RenderOptions {
            scale: Some(scale),
            ..RenderOptions::default()
        };
        let img = render_field(&f.view(), &opts).unwrap();
        assert_eq!(img.width(), 40 * scale + COLORBAR_WIDTH);
        assert_eq!(img.height(), 30 * scale);
        assert_eq!(
            opts.output_size(40, 30),
            (u64::from(img.width()), u64::from(img.height()))
        );
    }
    let auto = RenderOptions::default();
    assert_eq!(auto.scale_for(40, 30), 4);
    assert_eq!(auto.scale_for(500, 100), 2);
    assert_eq!(auto.scale_for(1000, 100), 1);
    assert_eq!(auto.scale_for(5000, 100), 1);
    assert_eq!(auto.arrow_spacing_for(40, 30), 4.0);
    assert_eq!(auto.arrow_spacing_for(400, 30), 10.0);
    let img = render_field(&f.view(), &auto).unwrap();
    assert_eq!(img.dimensions(), (160 + COLORBAR_WIDTH, 120));
}

#[test]
fn obstacle_unreachable_and_colour_order() {
    let f = Synthetic::new(60, 40);
    let s = 2;
    let opts = RenderOptions {
        scale: Some(s),
        isocurves: 0,
        arrow_spacing: Some(1000.0), // one arrow at (500, 500): outside, so none
    };
    let img = render_field(&f.view(), &opts).unwrap();
    let px = |x: usize, y: usize| img.get_pixel(x as u32 * s + 1, y as u32 * s + 1).0;
    // Centre of the round obstacle.
    assert_eq!(px(24, 20), OBSTACLE_COLOUR);
    // Inside the unreachable pocket.
    assert_eq!(px(1, 1), UNREACHABLE_COLOUR);
    // Low φ near the target (but off the red marker) is darker and bluer than high φ.
    let low = px(48 + 5, 20);
    let high = px(1, 39);
    assert!(luminance(low) < luminance(high), "{low:?} vs {high:?}");
    assert!(low[2] > low[0] && high[0] > high[2], "{low:?} vs {high:?}");
    // The far corner has the maximum φ, so it is (nearly) the top colour.
    let top = colormap(1.0);
    assert!(
        high.iter().zip(top).all(|(a, b)| a.abs_diff(b) <= 20),
        "{high:?}"
    );
    // Colour bar: low at the bottom, high at the top, background white.
    let bx = 60 * s + COLORBAR_WIDTH / 2;
    let bottom = img.get_pixel(bx, img.height() - 12).0;
    let upper = img.get_pixel(bx, 12).0;
    assert!(luminance(bottom) < luminance(upper));
    assert_eq!(img.get_pixel(img.width() - 1, 0).0, [255, 255, 255]);
}

#[test]
fn isocurves_and_arrows_are_drawn_on_free_space_only() {
    let f = Synthetic::new(60, 40);
    let plain = RenderOptions {
        scale: Some(2),
        isocurves: 0,
        arrow_spacing: Some(1000.0),
    };
    let base = render_field(&f.view(), &plain).unwrap();
    let with_iso = render_field(
        &f.view(),
        &RenderOptions {
            isocurves: 10,
            ..plain.clone()
        },
    )
    .unwrap();
    let with_arrows = render_field(
        &f.view(),
        &RenderOptions {
            arrow_spacing: Some(6.0),
            ..plain.clone()
        },
    )
    .unwrap();
    let changed = |img: &RgbImage, brighter: bool| {
        base.pixels()
            .zip(img.pixels())
            .filter(|(a, b)| {
                let (la, lb) = (luminance(a.0), luminance(b.0));
                if brighter {
                    lb > la + 1.0
                } else {
                    lb + 1.0 < la
                }
            })
            .count()
    };
    assert!(changed(&with_iso, true) > 200);
    assert!(changed(&with_arrows, false) > 50);
    // Obstacle interior stays exact.
    for img in [&with_iso, &with_arrows] {
        assert_eq!(img.get_pixel(24 * 2, 20 * 2).0, OBSTACLE_COLOUR);
    }
}

#[test]
fn flat_field_and_all_nan_do_not_panic() {
    let (w, h) = (5, 4);
    let free = vec![true; w * h];
    let dir = vec![[f64::NAN; 2]; w * h];
    for phi in [vec![1.0; w * h], vec![f64::NAN; w * h]] {
        let view = FieldView {
            width: w,
            height: h,
            stride: w,
            offset: 0,
            free: &free,
            phi: &phi,
            direction: &dir,
            target: [f64::NAN, 0.0],
            target_radius: 0.0,
        };
        let img = render_field(&view, &RenderOptions::default()).unwrap();
        assert_eq!(
            img.dimensions(),
            (w as u32 * 4 + COLORBAR_WIDTH, h as u32 * 4)
        );
    }
}

#[test]
fn bad_input_is_an_error() {
    let f = Synthetic::new(10, 8);
    let short = &f.phi[..79];
    let mut view = f.view();
    view.phi = short;
    let e = render_field(&view, &RenderOptions::default()).unwrap_err();
    assert!(e.to_string().contains("'phi' has 79 values"), "{e}");

    let mut view = f.view();
    view.direction = &f.dir[..3];
    assert!(render_field(&view, &RenderOptions::default()).is_err());

    let opts = RenderOptions {
        scale: Some(0),
        ..RenderOptions::default()
    };
    assert!(render_field(&f.view(), &opts).is_err());

    let empty = FieldView {
        width: 0,
        height: 0,
        stride: 0,
        offset: 0,
        free: &[],
        phi: &[],
        direction: &[],
        target: [0.0, 0.0],
        target_radius: 0.0,
    };
    assert!(render_field(&empty, &RenderOptions::default()).is_err());
}

#[test]
fn save_png_round_trip() {
    let f = Synthetic::new(30, 20);
    let img = render_field(&f.view(), &RenderOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("field.png");
    save_png(&p, &img).unwrap();
    let back = image::open(&p).unwrap().to_rgb8();
    assert_eq!(back, img);
    let e = save_png(&dir.path().join("no/such/dir/x.png"), &img).unwrap_err();
    assert!(e.to_string().contains("x.png"), "{e}");
}

/// A view into padded storage (rows `stride` apart, junk in the padding) draws the
/// same picture as the row-major arrays, at scale 1 and scaled up.
#[test]
fn padded_storage_draws_like_row_major() {
    let f = Synthetic::new(37, 23);
    let (pad, stride) = (2, 37 + 5);
    let len = (23 + 2 * pad) * stride;
    let mut free = vec![true; len];
    let mut phi = vec![-1e9; len];
    let mut dir = vec![[7.0, 7.0]; len];
    let offset = pad * stride + pad;
    for y in 0..f.h {
        for x in 0..f.w {
            let (i, j) = (y * f.w + x, offset + y * stride + x);
            (free[j], phi[j], dir[j]) = (f.free[i], f.phi[i], f.dir[i]);
        }
    }
    let padded = FieldView {
        stride,
        offset,
        free: &free,
        phi: &phi,
        direction: &dir,
        ..f.view()
    };
    for scale in [1, 3] {
        let opts = RenderOptions {
            scale: Some(scale),
            arrow_spacing: Some(4.0),
            ..RenderOptions::default()
        };
        let a = render_field(&f.view(), &opts).unwrap();
        assert_eq!(render_field(&padded, &opts).unwrap(), a, "scale {scale}");
    }
    let too_narrow = FieldView {
        stride: f.w - 1,
        ..f.view()
    };
    let e = render_field(&too_narrow, &RenderOptions::default()).unwrap_err();
    assert!(e.to_string().contains("stride"), "{e}");
    let short = FieldView {
        offset: 1,
        ..f.view()
    };
    assert!(render_field(&short, &RenderOptions::default()).is_err());
}
