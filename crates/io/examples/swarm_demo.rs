//! Writes `/tmp/swarm-demo.gif`, `/tmp/swarm-frame.png` (frame 10 of the GIF, decoded)
//! and `/tmp/reach-demo.png` from synthetic data.
//!
//! Run with `cargo run --release -p swarmsteer-io --example swarm_demo`; set
//! `SWARM_DEMO_ROBOTS` (default 300) to time larger swarms.

use std::collections::VecDeque;
use std::fs::File;
use std::path::Path;
use std::time::Instant;

use image::{Rgb, RgbImage};
use swarmsteer_io::{
    AnimationOptions, FieldView, RenderOptions, RobotMark, Series, SwarmFrame, render_field,
    render_reach_plot, save_png, write_swarm_gif,
};

const W: usize = 160;
const H: usize = 100;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // A map with two round obstacles, a wall with a gap, and a walled-off pocket.
    let mut free = vec![true; W * H];
    for y in 0..H {
        for x in 0..W {
            let (fx, fy) = (x as f64, y as f64);
            let blocked = (fx - 55.0).hypot(fy - 30.0) < 12.0
                || (fx - 95.0).hypot(fy - 70.0) < 14.0
                || (x == 120 && !(40..60).contains(&y))
                || ((x == 20 || y == 80) && x <= 20 && y >= 80);
            free[y * W + x] = !blocked;
        }
    }
    let target = [145.0, 50.0];
    // φ: geodesic (8-neighbour BFS-like Dijkstra on a grid) distance to the target.
    let mut phi = vec![f64::INFINITY; W * H];
    let t = target[1] as usize * W + target[0] as usize;
    phi[t] = 0.0;
    let mut queue = VecDeque::from([t]);
    while let Some(i) = queue.pop_front() {
        let (x, y) = ((i % W) as i64, (i / W) as i64);
        for (dx, dy) in [
            (-1, 0),
            (1, 0),
            (0, -1),
            (0, 1),
            (-1, -1),
            (1, 1),
            (-1, 1),
            (1, -1),
        ] {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= W as i64 || ny >= H as i64 {
                continue;
            }
            let j = ny as usize * W + nx as usize;
            let d = phi[i] + f64::from((dx * dx + dy * dy) as u8).sqrt();
            if free[j] && d < phi[j] {
                phi[j] = d;
                queue.push_back(j);
            }
        }
    }
    for (p, f) in phi.iter_mut().zip(&free) {
        if !f || p.is_infinite() {
            *p = f64::NAN;
        }
    }
    let mut dir = vec![[f64::NAN; 2]; W * H];
    for y in 1..H - 1 {
        for x in 1..W - 1 {
            let i = y * W + x;
            let g = [phi[i + 1] - phi[i - 1], phi[i + W] - phi[i - W]];
            let n = g[0].hypot(g[1]);
            if n.is_finite() && n > 0.0 {
                dir[i] = [-g[0] / n, -g[1] / n];
            }
        }
    }
    let view = FieldView {
        width: W,
        height: H,
        stride: W,
        offset: 0,
        free: &free,
        phi: &phi,
        direction: &dir,
        target,
        target_radius: 4.0,
    };
    let ropts = RenderOptions::default();
    let scale = ropts.scale_for(W, H);
    let background = render_field(&view, &ropts)?;

    // 300 robots drifting right along a sine path; some get stuck, a few are in the
    // pocket (not connected), the rest arrive near the target.
    let n: usize = std::env::var("SWARM_DEMO_ROBOTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    let steps = 600;
    let mut frames = Vec::with_capacity(steps);
    for s in 0..steps {
        let tt = s as f64 / steps as f64;
        let mut positions = Vec::with_capacity(n);
        let mut marks = Vec::with_capacity(n);
        for r in 0..n {
            let (x0, y0) = (8.0 + (r % 20) as f64 * 1.6, 12.0 + (r / 20) as f64 * 4.0);
            if r % 60 == 0 {
                // In the pocket: jiggles in place.
                positions.push([
                    5.0 + (r / 60) as f64 * 2.5,
                    88.0 + (tt * 20.0 + r as f64).sin(),
                ]);
                marks.push(RobotMark::Left);
                continue;
            }
            let speed = 0.8 + 0.4 * ((r * 37 % 100) as f64 / 100.0);
            let progress = (tt * speed * 1.3).min(1.0);
            let stuck_at = if r % 23 == 0 { Some(0.35) } else { None };
            let p = stuck_at.map_or(progress, |a: f64| progress.min(a));
            let x = x0 + (target[0] - 3.0 - x0) * p;
            let y = y0 + (target[1] - y0) * p + 9.0 * (p * 9.0).sin() * (1.0 - p);
            positions.push([x, y]);
            marks.push(if p >= 1.0 {
                RobotMark::Arrived
            } else if stuck_at.is_some() && p >= 0.35 {
                RobotMark::Stuck
            } else {
                RobotMark::Active
            });
        }
        let a = tt * 9.0;
        frames.push(SwarmFrame {
            step: s,
            positions,
            marks,
            direction: Some([1.0, 0.8 * a.cos()]),
        });
    }
    let gif_path = Path::new("/tmp/swarm-demo.gif");
    let start = Instant::now();
    write_swarm_gif(
        gif_path,
        &background,
        W,
        H,
        scale,
        &frames,
        &AnimationOptions::default(),
    )?;
    println!(
        "wrote {} ({} steps → 200 frames, {} KiB) in {:.2} s",
        gif_path.display(),
        steps,
        std::fs::metadata(gif_path)?.len() / 1024,
        start.elapsed().as_secs_f64()
    );

    // Frame 10, decoded and composited (later frames store only what changed).
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(File::open(gif_path)?)?;
    let mut canvas = RgbImage::new(u32::from(dec.width()), u32::from(dec.height()));
    let mut k = 0;
    while let Some(f) = dec.read_next_frame()? {
        for (i, px) in f.buffer.chunks_exact(4).enumerate() {
            if px[3] != 0 {
                let (x, y) = (i as u32 % u32::from(f.width), i as u32 / u32::from(f.width));
                let p = Rgb([px[0], px[1], px[2]]);
                canvas.put_pixel(x + u32::from(f.left), y + u32::from(f.top), p);
            }
        }
        if k == 10 {
            save_png(Path::new("/tmp/swarm-frame.png"), &canvas)?;
            println!("wrote /tmp/swarm-frame.png (frame {k})");
        }
        k += 1;
    }
    save_png(Path::new("/tmp/swarm-last.png"), &canvas)?;
    println!("wrote /tmp/swarm-last.png (frame {})", k - 1);

    // Reached fraction: three controllers, one with a band over seeds.
    let logistic = |s: f64, mid: f64, rate: f64, top: f64| top / (1.0 + (-(s - mid) / rate).exp());
    let len = 3000;
    let geodesic: Vec<f64> = (0..len)
        .map(|s| logistic(s as f64, 900.0, 160.0, 0.98))
        .collect();
    let band = (
        geodesic
            .iter()
            .enumerate()
            .map(|(s, v)| (v - 0.06 * (s as f64 / 800.0).min(1.0)).max(0.0))
            .collect(),
        geodesic
            .iter()
            .enumerate()
            .map(|(s, v)| (v + 0.05 * (s as f64 / 800.0).min(1.0)).min(1.0))
            .collect(),
    );
    let series = [
        Series {
            label: "geodesic guard (mean of 10 seeds)".into(),
            values: geodesic,
            band: Some(band),
        },
        Series {
            label: "greedy".into(),
            values: (0..len)
                .map(|s| logistic(s as f64, 1400.0, 300.0, 0.81))
                .collect(),
            band: None,
        },
        Series {
            label: "random walk".into(),
            values: (0..2000)
                .map(|s| 0.35 * (s as f64 / 2000.0).powf(1.5))
                .collect(),
            band: None,
        },
    ];
    let plot = render_reach_plot("Robots at the target", "step", &series, 800, 500)?;
    save_png(Path::new("/tmp/reach-demo.png"), &plot)?;
    println!("wrote /tmp/reach-demo.png");
    Ok(())
}
