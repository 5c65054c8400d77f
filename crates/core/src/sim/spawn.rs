//! Drawing robots at random in rectangles.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::error::CoreError;
use crate::field::Field;

/// `count` robots drawn uniformly among the free nodes connected to the target
/// inside the half-open rectangles `[x0, x1) × [y0, y1)` (all rectangles pooled,
/// each node once), with a generator seeded by `seed`. Robots sit at node centres,
/// drawn with replacement when there are fewer nodes than robots.
///
/// # Errors
/// [`CoreError::EmptyRegion`] when the rectangles hold no usable node,
/// [`CoreError::NoRobots`] for `count = 0`.
pub fn spawn_in_regions(
    field: &Field<2>,
    regions: &[[f64; 4]],
    count: usize,
    seed: u64,
) -> Result<Vec<[f64; 2]>, CoreError> {
    if count == 0 {
        return Err(CoreError::NoRobots);
    }
    let [w, h] = field.grid().shape();
    let mut nodes: Vec<[isize; 2]> = Vec::new();
    let mut seen = vec![false; w * h];
    for (index, r) in regions.iter().enumerate() {
        let before = nodes.len();
        let (x0, x1) = (
            r[0].ceil().max(0.0) as isize,
            (r[2].ceil() as isize).min(w as isize),
        );
        let (y0, y1) = (
            r[1].ceil().max(0.0) as isize,
            (r[3].ceil() as isize).min(h as isize),
        );
        for y in y0..y1 {
            for x in x0..x1 {
                let k = y as usize * w + x as usize;
                if field.is_reachable([x, y]) && !field.is_target_node([x, y]) && !seen[k] {
                    seen[k] = true;
                    nodes.push([x, y]);
                }
            }
        }
        if nodes.len() == before {
            return Err(CoreError::EmptyRegion {
                index,
                region: r.to_vec(),
            });
        }
    }
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut out = Vec::with_capacity(count);
    if nodes.len() >= count {
        // Partial Fisher–Yates: distinct nodes.
        for i in 0..count {
            let j = rng.random_range(i..nodes.len());
            nodes.swap(i, j);
            out.push(nodes[i].map(|v| v as f64));
        }
    } else {
        for _ in 0..count {
            out.push(nodes[rng.random_range(0..nodes.len())].map(|v| v as f64));
        }
    }
    Ok(out)
}
