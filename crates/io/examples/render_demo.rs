//! Renders a synthetic field (200×120 map, round obstacle, φ = distance to the target
//! around the obstacle approximated by a straight-line distance) to a PNG.
//!
//! `cargo run -p swarmsteer-io --example render_demo [OUT.png]` (default /tmp/io-demo.png).

use std::path::PathBuf;

use swarmsteer_io::{FieldView, RenderOptions, render_field, save_png};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::env::args()
        .nth(1)
        .map_or_else(|| PathBuf::from("/tmp/io-demo.png"), PathBuf::from);
    let (w, h) = (200usize, 120usize);
    let target = [160.0, 60.0];
    let (cx, cy, r) = (95.0, 60.0, 28.0);
    let mut free = vec![true; w * h];
    let mut phi = vec![f64::NAN; w * h];
    let mut dir = vec![[f64::NAN; 2]; w * h];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (fx, fy) = (x as f64, y as f64);
            let wall = (x == 30 && y < 40) || (y == 40 && x <= 30);
            if (fx - cx).hypot(fy - cy) < r || wall || (x > 120 && x < 128 && y > 90) {
                free[i] = false;
                continue;
            }
            if x < 30 && y < 40 {
                continue; // walled-off pocket: unreachable
            }
            let (dx, dy) = (fx - target[0], fy - target[1]);
            let d = dx.hypot(dy);
            // Add a swirl so the isocurves are not plain circles.
            phi[i] = d + 6.0 * (fy / 17.0).sin();
        }
    }
    // direction = −∇φ, normalised, by central differences over finite neighbours.
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !phi[i].is_finite() {
                continue;
            }
            let at = |xx: usize, yy: usize| phi[yy * w + xx];
            let diff = |a: Option<f64>, b: Option<f64>| match (a, b) {
                (Some(a), Some(b)) => (b - a) / 2.0,
                (Some(a), None) => phi[i] - a,
                (None, Some(b)) => b - phi[i],
                (None, None) => 0.0,
            };
            let fin = |v: f64| v.is_finite().then_some(v);
            let gx = diff(
                (x > 0).then(|| at(x - 1, y)).and_then(fin),
                (x + 1 < w).then(|| at(x + 1, y)).and_then(fin),
            );
            let gy = diff(
                (y > 0).then(|| at(x, y - 1)).and_then(fin),
                (y + 1 < h).then(|| at(x, y + 1)).and_then(fin),
            );
            let n = gx.hypot(gy);
            dir[i] = if n > 0.0 {
                [-gx / n, -gy / n]
            } else {
                [0.0, 0.0]
            };
        }
    }
    let view = FieldView {
        width: w,
        height: h,
        stride: w,
        offset: 0,
        free: &free,
        phi: &phi,
        direction: &dir,
        target,
        target_radius: 4.0,
    };
    let img = render_field(&view, &RenderOptions::default())?;
    save_png(&out, &img)?;
    println!("wrote {} ({}×{})", out.display(), img.width(), img.height());
    Ok(())
}
