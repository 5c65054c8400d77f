use super::*;
use image::Rgb;
use std::fs::File;

/// Decodes a GIF and composites its frames (frames only store what changed).
fn decode(path: &Path) -> (u32, u32, Vec<RgbImage>, Vec<u16>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(File::open(path).unwrap()).unwrap();
    let (w, h) = (u32::from(dec.width()), u32::from(dec.height()));
    let mut canvas = RgbImage::new(w, h);
    let mut frames = Vec::new();
    let mut delays = Vec::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        for y in 0..u32::from(f.height) {
            for x in 0..u32::from(f.width) {
                let i = ((y * u32::from(f.width) + x) * 4) as usize;
                if f.buffer[i + 3] != 0 {
                    let (cx, cy) = (x + u32::from(f.left), y + u32::from(f.top));
                    canvas.put_pixel(cx, cy, Rgb([f.buffer[i], f.buffer[i + 1], f.buffer[i + 2]]));
                }
            }
        }
        frames.push(canvas.clone());
        delays.push(f.delay);
    }
    (w, h, frames, delays)
}

/// A smooth 60×40 background at scale 2 plus a 20-px strip on the right.
fn background() -> RgbImage {
    RgbImage::from_fn(140, 80, |x, y| {
        if x >= 120 {
            Rgb([255, 255, 255])
        } else {
            Rgb([(x * 2) as u8, (y * 3) as u8, 120])
        }
    })
}

fn frame(step: usize, positions: Vec<[f64; 2]>, marks: Vec<RobotMark>) -> SwarmFrame {
    SwarmFrame {
        step,
        positions,
        marks,
        direction: Some([1.0, -0.5]),
    }
}

fn close(a: [u8; 3], b: [u8; 3], tol: i32) -> bool {
    a.iter()
        .zip(&b)
        .all(|(&p, &q)| (i32::from(p) - i32::from(q)).abs() <= tol)
}

#[test]
fn three_frames_decode_with_robot_colours() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("swarm.gif");
    let marks = vec![
        RobotMark::Active,
        RobotMark::Arrived,
        RobotMark::Stuck,
        RobotMark::Left,
    ];
    let frames: Vec<SwarmFrame> = (0..3)
        .map(|k| {
            let dx = 5.0 * k as f64;
            frame(
                k * 10,
                vec![
                    [30.0 + dx, 20.0],
                    [40.0, 30.0],
                    [50.0, 10.0 + dx],
                    [f64::NAN, 3.0],
                ],
                marks.clone(),
            )
        })
        .collect();
    write_swarm_gif(
        &path,
        &background(),
        60,
        40,
        2,
        &frames,
        &AnimationOptions::default(),
    )
    .unwrap();
    let (w, h, decoded, delays) = decode(&path);
    assert_eq!((w, h), (140, 80));
    assert_eq!(decoded.len(), 3);
    assert_eq!(delays, [6, 6, FINAL_HOLD_CS]);
    let at = |img: &RgbImage, p: [f64; 2]| {
        img.get_pixel(((p[0] + 0.5) * 2.0) as u32, ((p[1] + 0.5) * 2.0) as u32)
            .0
    };
    for (k, img) in decoded.iter().enumerate() {
        let dx = 5.0 * k as f64;
        assert_eq!(at(img, [30.0 + dx, 20.0]), ACTIVE_COLOUR, "frame {k}");
        assert_eq!(at(img, [40.0, 30.0]), ARRIVED_COLOUR, "frame {k}");
        assert_eq!(at(img, [50.0, 10.0 + dx]), STUCK_COLOUR, "frame {k}");
    }
    // Where the robot of frame 0 was, frame 2 shows the dimmed background again, and
    // the colour strip is kept (dimmed).
    let bg = background();
    let (x, y) = (61, 41);
    let want = bg
        .get_pixel(x, y)
        .0
        .map(|c| (f64::from(c) * DIM).round() as u8);
    assert!(
        close(decoded[2].get_pixel(x, y).0, want, 16),
        "{:?} vs {want:?}",
        decoded[2].get_pixel(x, y)
    );
    assert!(close(decoded[2].get_pixel(130, 70).0, [199; 3], 2));
    // The inset is white around the arrow.
    assert_eq!(decoded[0].get_pixel(7, 14).0, [255; 3]);
}

#[test]
fn subsampling_keeps_first_and_last() {
    assert_eq!(subsample_indices(10, 4), [0, 3, 6, 9]);
    assert_eq!(subsample_indices(3, 200), [0, 1, 2]);
    assert_eq!(subsample_indices(5, 0), [0, 4]);
    let s = subsample_indices(3000, 200);
    assert_eq!(s.len(), 200);
    assert_eq!((s[0], s[199]), (0, 2999));
    assert!(s.windows(2).all(|w| w[0] < w[1]));

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub.gif");
    let frames: Vec<SwarmFrame> = (0..7)
        .map(|k| {
            frame(
                k,
                vec![[5.0 + 7.0 * k as f64, 20.0]],
                vec![RobotMark::Active],
            )
        })
        .collect();
    let opts = AnimationOptions {
        max_frames: 3,
        ..AnimationOptions::default()
    };
    write_swarm_gif(&path, &background(), 60, 40, 2, &frames, &opts).unwrap();
    let (_, _, decoded, _) = decode(&path);
    assert_eq!(decoded.len(), 3);
    let at = |img: &RgbImage, x: f64| img.get_pixel(((x + 0.5) * 2.0) as u32, 41).0;
    assert_eq!(at(&decoded[0], 5.0), ACTIVE_COLOUR);
    assert_eq!(at(&decoded[1], 5.0 + 21.0), ACTIVE_COLOUR);
    assert_eq!(at(&decoded[2], 5.0 + 42.0), ACTIVE_COLOUR);
    assert_ne!(at(&decoded[2], 5.0), ACTIVE_COLOUR);
}

#[test]
fn downscales_to_max_width() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.gif");
    let frames = [frame(0, vec![[40.0, 30.0]], vec![RobotMark::Arrived])];
    let opts = AnimationOptions {
        max_width: 70,
        robot_radius_px: Some(2.0),
        ..AnimationOptions::default()
    };
    write_swarm_gif(&path, &background(), 60, 40, 2, &frames, &opts).unwrap();
    let (w, h, decoded, _) = decode(&path);
    assert_eq!((w, h, decoded.len()), (70, 40, 1));
    assert_eq!(decoded[0].get_pixel(40, 30).0, ARRIVED_COLOUR);
}

#[test]
fn invalid_input_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.gif");
    let bg = background();
    let opts = AnimationOptions::default();
    let bad = [frame(
        3,
        vec![[1.0, 1.0], [2.0, 2.0]],
        vec![RobotMark::Active],
    )];
    let err = write_swarm_gif(&path, &bg, 60, 40, 2, &bad, &opts).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("bad.gif") && msg.contains("2 positions but 1 marks"),
        "{msg}"
    );
    let err = write_swarm_gif(&path, &bg, 60, 40, 2, &[], &opts).unwrap_err();
    assert!(err.to_string().contains("no frames"), "{err}");
    let ok = [frame(0, vec![], vec![])];
    let err = write_swarm_gif(&path, &bg, 71, 40, 2, &ok, &opts).unwrap_err();
    assert!(err.to_string().contains("does not fit"), "{err}");
    assert!(write_swarm_gif(&path, &bg, 60, 40, 0, &ok, &opts).is_err());
    let zero = AnimationOptions {
        robot_radius_px: Some(0.0),
        ..opts.clone()
    };
    assert!(write_swarm_gif(&path, &bg, 60, 40, 2, &ok, &zero).is_err());
    let missing = dir.path().join("no/such/dir.gif");
    let err = write_swarm_gif(&missing, &bg, 60, 40, 2, &ok, &opts).unwrap_err();
    assert!(matches!(err, IoError::Write { .. }), "{err}");
}

#[test]
fn median_cut_limits_colours() {
    let pixels: Vec<[u8; 3]> = (0..4096u32)
        .map(|i| [(i % 256) as u8, (i / 16) as u8, (i * 7 % 256) as u8])
        .collect();
    let pal = median_cut(&pixels, 240);
    assert!(pal.len() <= 240 && pal.len() > 200, "{}", pal.len());
    let idx = map_to_palette(&pixels, &pal);
    let err: f64 = pixels
        .iter()
        .zip(&idx)
        .map(|(p, &i)| {
            let q = pal[usize::from(i)];
            (0..3)
                .map(|c| (f64::from(p[c]) - f64::from(q[c])).abs())
                .sum::<f64>()
        })
        .sum::<f64>()
        / pixels.len() as f64;
    assert!(err < 40.0, "mean error {err}");
    // Few colours are kept exactly.
    let few = [[1, 2, 3], [200, 100, 0], [1, 2, 3]];
    let pal = median_cut(&few, 240);
    assert_eq!(pal.len(), 2);
    let idx = map_to_palette(&few, &pal);
    assert_eq!(pal[usize::from(idx[1])], [200, 100, 0]);
}

#[test]
fn painted_frames_are_the_gif_frames_pixel_for_pixel() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("swarm.gif");
    let marks = vec![RobotMark::Active, RobotMark::Arrived, RobotMark::Stuck];
    let frames: Vec<SwarmFrame> = (0..4)
        .map(|k| {
            let dx = 4.0 * k as f64;
            frame(
                k * 7,
                vec![[10.0 + dx, 20.0], [40.0, 12.0 + dx], [55.0, 30.0]],
                marks.clone(),
            )
        })
        .collect();
    let opts = AnimationOptions::default();
    write_swarm_gif(&path, &background(), 60, 40, 2, &frames, &opts).unwrap();
    let (w, h, decoded, _) = decode(&path);
    let painter = SwarmPainter::new(&background(), 60, 40, 2, &frames, &opts).unwrap();
    assert_eq!(painter.size(), (w, h));
    for (k, f) in frames.iter().enumerate() {
        assert!(painter.rgb(f) == decoded[k], "frame {k} differs");
    }
    // A robot moved: the frames differ where it was drawn.
    assert!(painter.rgb(&frames[0]) != painter.rgb(&frames[1]));
    let bad = frame(0, vec![[1.0, 1.0]], vec![]);
    let e = SwarmPainter::new(&background(), 60, 40, 2, &[bad], &opts).unwrap_err();
    assert!(e.to_string().contains("1 positions but 0 marks"), "{e}");
    let e = SwarmPainter::new(&background(), 600, 40, 2, &frames, &opts).unwrap_err();
    assert!(e.to_string().contains("does not fit"), "{e}");
}
