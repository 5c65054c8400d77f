//! The target q_t: a node or a disk of nodes where φ = 0.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, non_negative};
use crate::grid::Grid;
use crate::layout::axis_offsets;

/// A target position with an optional radius.
///
/// With `radius = 0` the target is the single node nearest to `position`; with
/// `radius = r > 0` it is every free node within Euclidean distance `r` of
/// `position` that can be reached from the centre node without leaving the disk (so a
/// disk never leaks through a thin wall).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Target<const D: usize> {
    /// Position in grid coordinates (x = column, y = row).
    #[serde(with = "serde_array")]
    pub position: [f64; D],
    /// Radius of the target disk in grid units; 0 for a single node.
    pub radius: f64,
}

impl<const D: usize> Target<D> {
    /// A single-node target.
    pub fn point(position: [f64; D]) -> Self {
        Self {
            position,
            radius: 0.0,
        }
    }

    /// Check what can be checked without a map: a finite position and a finite
    /// radius ≥ 0.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] naming `target` or `target_radius`.
    pub fn validate(&self) -> Result<(), CoreError> {
        if let Some(&p) = self.position.iter().find(|p| !p.is_finite()) {
            return Err(CoreError::InvalidParameter {
                name: "target",
                value: p,
                reason: "coordinates must be finite numbers",
            });
        }
        non_negative("target_radius", self.radius)?;
        Ok(())
    }

    /// The padded indices of the target's nodes on `grid`, centre node first.
    ///
    /// # Errors
    /// [`CoreError::TargetOutside`], [`CoreError::TargetInObstacle`], or
    /// [`CoreError::InvalidParameter`] for a NaN/negative radius.
    pub fn nodes(&self, grid: &Grid<D>) -> Result<Vec<usize>, CoreError> {
        non_negative("target_radius", self.radius)?;
        let layout = grid.layout();
        let outside = || CoreError::TargetOutside {
            position: self.position.to_vec(),
            shape: layout.shape.to_vec(),
        };
        let mut centre = [0isize; D];
        for k in 0..D {
            let p = self.position[k];
            if !p.is_finite() || p < -0.5 || p >= layout.shape[k] as f64 - 0.5 {
                return Err(outside());
            }
            centre[k] = (p.round() as isize).clamp(0, layout.shape[k] as isize - 1);
        }
        if !grid.is_free(centre) {
            return Err(CoreError::TargetInObstacle {
                position: self.position.to_vec(),
                node: centre.iter().map(|&c| c as usize).collect(),
            });
        }
        let start = layout.index_signed(centre);
        let mut nodes = vec![start];
        if self.radius > 0.0 {
            let free = grid.free_padded();
            let axes = axis_offsets::<D>();
            let mut seen = std::collections::HashSet::from([start]);
            let mut head = 0;
            while head < nodes.len() {
                let c = layout.coords(nodes[head]);
                head += 1;
                for o in &axes {
                    let mut n = c;
                    let mut d2 = 0.0;
                    for k in 0..D {
                        n[k] += o[k];
                        d2 += (n[k] as f64 - self.position[k]).powi(2);
                    }
                    if !layout.contains(n) || d2 > self.radius * self.radius {
                        continue;
                    }
                    let i = layout.index_signed(n);
                    if free[i] && seen.insert(i) {
                        nodes.push(i);
                    }
                }
            }
        }
        Ok(nodes)
    }
}

/// Serde support for `[f64; D]` with const `D` (serde derives only small fixed sizes).
pub(crate) mod serde_array {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, const D: usize>(v: &[f64; D], s: S) -> Result<S::Ok, S::Error> {
        v.as_slice().serialize(s)
    }

    pub fn deserialize<'de, De: Deserializer<'de>, const D: usize>(
        d: De,
    ) -> Result<[f64; D], De::Error> {
        let v = Vec::<f64>::deserialize(d)?;
        v.try_into().map_err(|v: Vec<f64>| {
            De::Error::custom(format!("expected {D} coordinates, found {}", v.len()))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid2;

    #[test]
    fn disk_does_not_leak_through_a_wall() {
        // 9×5 map with a vertical wall at x = 4.
        let mut free = vec![true; 45];
        for y in 0..5 {
            free[y * 9 + 4] = false;
        }
        let g = Grid2::new([9, 5], &free).unwrap();
        let t = Target {
            position: [3.0, 2.0],
            radius: 2.5,
        };
        let nodes = t.nodes(&g).unwrap();
        assert!(nodes.iter().all(|&i| g.layout().coords(i)[0] < 4));
        assert_eq!(nodes[0], g.layout().index([3, 2]));
        assert!(nodes.len() > 5);
    }

    #[test]
    fn bad_targets_are_errors() {
        let mut free = vec![true; 16];
        free[5] = false;
        let g = Grid2::new([4, 4], &free).unwrap();
        assert!(matches!(
            Target::point([1.0, 1.0]).nodes(&g),
            Err(CoreError::TargetInObstacle { .. })
        ));
        assert!(matches!(
            Target::point([4.0, 1.0]).nodes(&g),
            Err(CoreError::TargetOutside { .. })
        ));
        assert!(matches!(
            Target::point([-1.0, 1.0]).nodes(&g),
            Err(CoreError::TargetOutside { .. })
        ));
        let neg = Target {
            position: [0.0, 0.0],
            radius: -1.0,
        };
        assert!(matches!(
            neg.nodes(&g),
            Err(CoreError::InvalidParameter {
                name: "target_radius",
                ..
            })
        ));
        let nan = Target {
            position: [0.0, 0.0],
            radius: f64::NAN,
        };
        assert!(nan.nodes(&g).is_err());
        assert_eq!(Target::point([3.4, 0.0]).nodes(&g).unwrap().len(), 1);
    }
}
