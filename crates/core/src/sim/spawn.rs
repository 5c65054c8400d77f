//! Where the robots start: explicit positions, or robots drawn at random in rectangles.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::error::CoreError;
use crate::field::Field;

/// Where the robots start (the `spawn` of a scenario).
#[derive(Debug, Clone, PartialEq)]
pub enum Spawn {
    /// Explicit robot positions `[x, y]` in pixels (at least one, all finite).
    Points(Vec<[f64; 2]>),
    /// `count` robots drawn at random among the free positions inside the half-open
    /// rectangles `[x0, y0, x1, y1]` (`x0 ≤ x < x1`, `y0 ≤ y < y1`), see
    /// [`spawn_in_regions`].
    Regions {
        /// The rectangles (at least one, each with `x1 > x0` and `y1 > y0`).
        regions: Vec<[f64; 4]>,
        /// Number of robots (at least 1).
        count: usize,
        /// Seed of the random draw.
        seed: u64,
    },
}

impl Spawn {
    /// Number of robots this spawn produces.
    pub fn robot_count(&self) -> usize {
        match self {
            Spawn::Points(points) => points.len(),
            Spawn::Regions { count, .. } => *count,
        }
    }

    /// Check what can be checked without a map: at least one robot, finite
    /// coordinates, non-empty rectangles.
    ///
    /// # Errors
    /// [`CoreError::InvalidSpawn`] naming the point, the region or the count.
    pub fn validate(&self) -> Result<(), CoreError> {
        match self {
            Spawn::Points(points) => {
                if points.is_empty() {
                    return Err(invalid("points", "no robots: the list is empty".into()));
                }
                for (i, p) in points.iter().enumerate() {
                    if let Some(k) = p.iter().position(|v| !v.is_finite()) {
                        return Err(invalid(
                            &format!("points[{i}][{k}]"),
                            format!("must be a finite number, found {}", p[k]),
                        ));
                    }
                }
                Ok(())
            }
            Spawn::Regions { regions, count, .. } => check_regions(regions, *count),
        }
    }

    /// The start positions on `field`: the points as given, or the robots drawn in the
    /// regions.
    ///
    /// # Errors
    /// As [`Spawn::validate`], and [`CoreError::EmptyRegion`] for a region without a
    /// usable node.
    pub fn place(&self, field: &Field<2>) -> Result<Vec<[f64; 2]>, CoreError> {
        self.validate()?;
        match self {
            Spawn::Points(points) => Ok(points.clone()),
            Spawn::Regions {
                regions,
                count,
                seed,
            } => spawn_in_regions(field, regions, *count, *seed),
        }
    }
}

fn invalid(key: &str, reason: String) -> CoreError {
    CoreError::InvalidSpawn {
        key: key.to_string(),
        reason,
    }
}

/// At least one robot and one region, finite and non-empty rectangles.
fn check_regions(regions: &[[f64; 4]], count: usize) -> Result<(), CoreError> {
    if count == 0 {
        return Err(invalid(
            "count",
            "no robots: must be at least 1, found 0".into(),
        ));
    }
    if regions.is_empty() {
        return Err(invalid("regions", "must list at least one region".into()));
    }
    for (i, r) in regions.iter().enumerate() {
        let key = format!("regions[{i}]");
        if let Some(k) = r.iter().position(|v| !v.is_finite()) {
            return Err(invalid(
                &format!("{key}[{k}]"),
                format!("must be a finite number, found {}", r[k]),
            ));
        }
        let [x0, y0, x1, y1] = *r;
        if x1 <= x0 {
            return Err(invalid(
                &key,
                format!("x1 ({x1}) must be greater than x0 ({x0})"),
            ));
        }
        if y1 <= y0 {
            return Err(invalid(
                &key,
                format!("y1 ({y1}) must be greater than y0 ({y0})"),
            ));
        }
    }
    Ok(())
}

/// `count` robots drawn uniformly among the free nodes connected to the target
/// inside the half-open rectangles `[x0, x1) × [y0, y1)` (all rectangles pooled,
/// each node once), with a generator seeded by `seed`. Robots sit at node centres,
/// drawn with replacement when there are fewer nodes than robots.
///
/// # Errors
/// [`CoreError::EmptyRegion`] when the rectangles hold no usable node,
/// [`CoreError::NoRobots`] for `count = 0`, [`CoreError::InvalidSpawn`] for an
/// empty list or a rectangle that is empty or not finite.
pub fn spawn_in_regions(
    field: &Field<2>,
    regions: &[[f64; 4]],
    count: usize,
    seed: u64,
) -> Result<Vec<[f64; 2]>, CoreError> {
    if count == 0 {
        return Err(CoreError::NoRobots);
    }
    check_regions(regions, count)?;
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
