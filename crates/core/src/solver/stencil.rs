//! Constant-coefficient stencils of the discrete operators.

/// A stencil: relative displacements and their coefficients.
#[derive(Debug, Clone, PartialEq)]
pub struct Stencil<const D: usize> {
    /// Displacements.
    pub offsets: Vec<[isize; D]>,
    /// Coefficient of each displacement.
    pub coefs: Vec<f64>,
}

impl<const D: usize> Stencil<D> {
    /// The negative 5-point (in 2-D; 2·D+1-point in general) Laplacian −Δ_h with unit
    /// spacing: 2·D at the centre, −1 at each axis neighbour. Symmetric positive
    /// definite once Dirichlet nodes are eliminated.
    pub fn laplacian() -> Self {
        let mut offsets = vec![[0isize; D]];
        let mut coefs = vec![2.0 * D as f64];
        for o in crate::layout::axis_offsets::<D>() {
            offsets.push(o);
            coefs.push(-1.0);
        }
        Self { offsets, coefs }
    }

    /// The biharmonic Δ_h² as the square of [`Stencil::laplacian`]: the 13-point
    /// stencil (20, −8, 2, 1) in 2-D.
    pub fn biharmonic() -> Self {
        let l = Self::laplacian();
        let mut out = Self {
            offsets: Vec::new(),
            coefs: Vec::new(),
        };
        for (a, ca) in l.offsets.iter().zip(&l.coefs) {
            for (b, cb) in l.offsets.iter().zip(&l.coefs) {
                let mut o = [0isize; D];
                for k in 0..D {
                    o[k] = a[k] + b[k];
                }
                match out.offsets.iter().position(|x| *x == o) {
                    Some(p) => out.coefs[p] += ca * cb,
                    None => {
                        out.offsets.push(o);
                        out.coefs.push(ca * cb);
                    }
                }
            }
        }
        out
    }

    /// Largest |displacement| component.
    pub fn radius(&self) -> usize {
        self.offsets
            .iter()
            .flat_map(|o| o.iter().map(|c| c.unsigned_abs()))
            .max()
            .unwrap_or(0)
    }

    /// Coefficient at the centre.
    pub fn centre(&self) -> f64 {
        self.offsets
            .iter()
            .zip(&self.coefs)
            .find(|(o, _)| o.iter().all(|&c| c == 0))
            .map_or(0.0, |(_, &c)| c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn biharmonic_is_the_13_point_stencil() {
        let b = Stencil::<2>::biharmonic();
        assert_eq!(b.offsets.len(), 13);
        assert_eq!(b.centre(), 20.0);
        let at = |o: [isize; 2]| b.coefs[b.offsets.iter().position(|x| *x == o).unwrap()];
        assert_eq!(at([1, 0]), -8.0);
        assert_eq!(at([1, 1]), 2.0);
        assert_eq!(at([0, -2]), 1.0);
        assert_eq!(b.coefs.iter().sum::<f64>(), 0.0);
        assert_eq!(b.radius(), 2);
        assert_eq!(Stencil::<3>::laplacian().centre(), 6.0);
    }
}
