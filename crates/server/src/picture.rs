//! What the page needs to draw a field: φ as colour indices, the isocurves and the
//! direction arrows, made once per field and cached.
//!
//! `GET /api/field` answers [`FieldPicture::meta`] (JSON): the map size, the target,
//! φ's range, the arrows `[x, y, ux, uy]` on a lattice, the colour map and the
//! colours of obstacles, unreachable space and robots, and the solve's statistics.
//! `GET /api/field.bin` answers [`FieldPicture::binary`], little-endian:
//!
//! | offset | type | meaning |
//! |---|---|---|
//! | 0 | u32 | magic [`FIELD_MAGIC`] (`"SWP1"`) |
//! | 4 | u32 | field version (as in the frames) |
//! | 8 | u32 | width `W` |
//! | 12 | u32 | height `H` |
//! | 16 | u32 | isocurve segments `m` |
//! | 20 | W·H × u8 | class per pixel, row-major: 0 obstacle, 1 free, 2 free but cut off from the target, 3 target |
//! | 20 + W·H | W·H × u8 | colour index of φ, 0 (lowest, at the target) … 255 (highest), into `colormap` of the JSON |
//! | 20 + 2·W·H | m × 4 × f32 | isocurve segments `x0, y0, x1, y1` (pixel coordinates) |
//!
//! The colours are those of the field picture and the swarm animation of
//! `swarmsteer-io` ([`swarmsteer_io::colormap`], [`swarmsteer_io::OBSTACLE_COLOUR`],
//! ...); the isocurves are [`swarmsteer_io::isocurves_at_levels`] at the levels of
//! [`swarmsteer_io::render_field`].

use serde_json::{Value, json};
use swarmsteer_core::Field;
use swarmsteer_io::{
    ACTIVE_COLOUR, ARRIVED_COLOUR, LEFT_COLOUR, OBSTACLE_COLOUR, RenderOptions, STUCK_COLOUR,
    UNREACHABLE_COLOUR, colormap, isocurves_at_levels,
};

/// The first four bytes of `/api/field.bin`, `"SWP1"` as a little-endian u32.
pub const FIELD_MAGIC: u32 = u32::from_le_bytes(*b"SWP1");

/// A field made ready for the page.
#[derive(Debug, Clone)]
pub struct FieldPicture {
    /// The field version it was made for.
    pub version: u32,
    /// `GET /api/field` (see the [module docs](self)).
    pub meta: Value,
    /// `GET /api/field.bin`.
    pub binary: Vec<u8>,
}

impl FieldPicture {
    /// Make the picture of `field` for version `version`, with `isocurves` levels
    /// evenly spaced strictly inside φ's range.
    pub fn new(field: &Field<2>, version: u32, isocurves: usize) -> Self {
        let grid = field.grid();
        let [w, h] = grid.shape();
        let phi = field.phi_array();
        let free = grid.layout().unpad_array(grid.free_padded());
        let (lo, hi) = phi
            .iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let range = if hi > lo { hi - lo } else { 0.0 };
        let mut class = vec![0u8; w * h];
        let mut index = vec![0u8; w * h];
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                let c = [x as isize, y as isize];
                class[i] = if !free[i] {
                    0
                } else if field.is_target_node(c) {
                    3
                } else if phi[i].is_finite() {
                    1
                } else {
                    2
                };
                if phi[i].is_finite() && range > 0.0 {
                    index[i] = ((phi[i] - lo) / range * 255.0).round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        let opts = RenderOptions::default();
        let levels: Vec<f64> = if range > 0.0 {
            (1..=isocurves)
                .map(|k| lo + range * k as f64 / (isocurves + 1) as f64)
                .collect()
        } else {
            Vec::new()
        };
        let segments = isocurves_at_levels(w, h, &phi, &levels);
        let mut binary = Vec::with_capacity(20 + 2 * w * h + 16 * segments.len());
        for v in [
            FIELD_MAGIC,
            version,
            w as u32,
            h as u32,
            segments.len() as u32,
        ] {
            binary.extend_from_slice(&v.to_le_bytes());
        }
        binary.extend_from_slice(&class);
        binary.extend_from_slice(&index);
        for [a, b] in &segments {
            for v in [a[0], a[1], b[0], b[1]] {
                binary.extend_from_slice(&(v as f32).to_le_bytes());
            }
        }
        // Arrows on the lattice of the field picture.
        let spacing = opts.arrow_spacing_for(w, h);
        let directions = field.direction_array();
        let mut arrows = Vec::new();
        let mut gy = spacing / 2.0;
        while gy < h as f64 {
            let mut gx = spacing / 2.0;
            while gx < w as f64 {
                let (x, y) = (gx.floor() as usize, gy.floor() as usize);
                let [ux, uy] = directions[y * w + x];
                if free[y * w + x] && ux.is_finite() && uy.is_finite() && ux.hypot(uy) > 1e-12 {
                    arrows.push([x as f64, y as f64, round4(ux), round4(uy)]);
                }
                gx += spacing;
            }
            gy += spacing;
        }
        let lut: Vec<[u8; 3]> = (0..256).map(|k| colormap(k as f64 / 255.0)).collect();
        let target = field.target();
        let meta = json!({
            "version": version,
            "width": w,
            "height": h,
            "target": target.position,
            "target_radius": target.radius,
            "phi_min": if lo.is_finite() { lo } else { 0.0 },
            "phi_max": if hi.is_finite() { hi } else { 0.0 },
            "isocurves": segments.len(),
            "levels": levels.len(),
            "arrow_spacing": spacing,
            "arrows": arrows,
            "colormap": lut,
            "colours": {
                "obstacle": OBSTACLE_COLOUR,
                "unreachable": UNREACHABLE_COLOUR,
                "active": ACTIVE_COLOUR,
                "arrived": ARRIVED_COLOUR,
                "stuck": STUCK_COLOUR,
                "cut_off": LEFT_COLOUR,
            },
            "stats": field.stats(),
        });
        Self {
            version,
            meta,
            binary,
        }
    }
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

#[cfg(test)]
mod tests {
    use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Pde, Target};

    use super::*;

    #[test]
    fn classes_colours_and_isocurves() {
        // A 20×10 room with a wall column at x = 10 (open at the bottom) and a
        // closed-off cell at the top-right corner.
        let (w, h) = (20, 10);
        let free: Vec<bool> = (0..w * h)
            .map(|i| {
                let wall = match (i % w, i / w) {
                    (10, y) => y < 7,
                    (18, 0) | (19, 1) => true,
                    _ => false,
                };
                !wall
            })
            .collect();
        let grid = Grid2::new([w, h], &free).unwrap();
        let params = FieldParams {
            pde: Pde::Harmonic,
            ..FieldParams::default()
        };
        let field = FieldSolver::new(grid, params)
            .unwrap()
            .solve(&Target::point([2.0, 2.0]))
            .unwrap();
        let p = FieldPicture::new(&field, 7, 8);
        let b = &p.binary;
        assert_eq!(&b[..4], b"SWP1");
        let u32_at = |o: usize| u32::from_le_bytes(b[o..o + 4].try_into().unwrap());
        assert_eq!((u32_at(4), u32_at(8), u32_at(12)), (7, 20, 10));
        let m = u32_at(16) as usize;
        assert!(m > 0);
        assert_eq!(b.len(), 20 + 2 * w * h + 16 * m);
        let class = &b[20..20 + w * h];
        assert_eq!(class[2 * w + 2], 3, "the target");
        assert_eq!(class[10], 0, "the wall");
        assert_eq!(class[19], 2, "the cut-off corner");
        assert_eq!(class[5 * w + 15], 1);
        let index = &b[20 + w * h..20 + 2 * w * h];
        // Far behind the wall φ is higher than next to the target.
        assert!(index[2 * w + 15] > index[2 * w + 3]);
        assert_eq!(p.meta["width"], 20);
        assert_eq!(p.meta["colormap"].as_array().unwrap().len(), 256);
        assert!(!p.meta["arrows"].as_array().unwrap().is_empty());
        assert_eq!(p.meta["isocurves"], m);
    }
}
