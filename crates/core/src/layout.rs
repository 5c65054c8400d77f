//! Padded linear indexing of a `D`-dimensional regular grid.
//!
//! Every internal array of the library is stored in a padded layout: the grid is
//! surrounded by `pad` layers of ghost nodes on every side, so that stencils of radius
//! ≤ `pad` can be applied with constant linear offsets and no bounds checks. Axis 0
//! (x) is the fastest-varying one, so a padded array is a sequence of contiguous
//! "rows" along x.

/// Padded row-major layout of a grid with `shape[k]` nodes along axis `k`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout<const D: usize> {
    /// Interior extent along each axis (axis 0 = x, axis 1 = y, ...).
    pub shape: [usize; D],
    /// Ghost layers on each side.
    pub pad: usize,
    /// Padded extent along each axis.
    pub padded: [usize; D],
    /// Linear stride of each axis in the padded array.
    pub strides: [usize; D],
    /// Total number of padded nodes.
    pub len: usize,
}

impl<const D: usize> Layout<D> {
    /// Layout of `shape` with `pad` ghost layers.
    pub fn new(shape: [usize; D], pad: usize) -> Self {
        let mut padded = [0; D];
        let mut strides = [0; D];
        let mut len = 1;
        for k in 0..D {
            padded[k] = shape[k] + 2 * pad;
            strides[k] = len;
            len *= padded[k];
        }
        Self {
            shape,
            pad,
            padded,
            strides,
            len,
        }
    }

    /// Number of interior nodes.
    pub fn nodes(&self) -> usize {
        self.shape.iter().product()
    }

    /// Padded index of the interior node at `c`.
    #[inline]
    pub fn index(&self, c: [usize; D]) -> usize {
        let mut i = 0;
        for k in 0..D {
            i += (c[k] + self.pad) * self.strides[k];
        }
        i
    }

    /// Padded index of a node given in interior coordinates that may reach into the
    /// padding (`-pad ≤ c[k] < shape[k] + pad`).
    #[inline]
    pub fn index_signed(&self, c: [isize; D]) -> usize {
        let mut i = 0isize;
        for k in 0..D {
            i += (c[k] + self.pad as isize) * self.strides[k] as isize;
        }
        i as usize
    }

    /// Linear offset of the relative displacement `o`.
    #[inline]
    pub fn offset(&self, o: [isize; D]) -> isize {
        let mut i = 0isize;
        for k in 0..D {
            i += o[k] * self.strides[k] as isize;
        }
        i
    }

    /// Interior coordinates of padded index `i` (which may lie in the padding, hence signed).
    #[inline]
    pub fn coords(&self, mut i: usize) -> [isize; D] {
        let mut c = [0isize; D];
        for k in 0..D {
            c[k] = (i % self.padded[k]) as isize - self.pad as isize;
            i /= self.padded[k];
        }
        c
    }

    /// Whether interior coordinates `c` lie inside the grid.
    #[inline]
    pub fn contains(&self, c: [isize; D]) -> bool {
        (0..D).all(|k| c[k] >= 0 && (c[k] as usize) < self.shape[k])
    }

    /// Length of one padded row along x.
    pub fn row_len(&self) -> usize {
        self.padded[0]
    }

    /// For padded row number `q` (row `q` spans `q*row_len .. (q+1)*row_len`), the
    /// interior coordinates of axes 1.. if the row is an interior row, else `None`.
    #[inline]
    pub fn interior_row(&self, mut q: usize) -> Option<[usize; D]> {
        let mut c = [0usize; D];
        for k in 1..D {
            let ck = q % self.padded[k];
            q /= self.padded[k];
            if ck < self.pad || ck >= self.pad + self.shape[k] {
                return None;
            }
            c[k] = ck - self.pad;
        }
        Some(c)
    }

    /// Copy an unpadded row-major array (axis 0 fastest) into a padded one, filling the
    /// padding with `fill`.
    pub fn pad_array<T: Copy>(&self, data: &[T], fill: T) -> Vec<T> {
        let mut out = vec![fill; self.len];
        let w = self.shape[0];
        for (r, chunk) in data.chunks(w.max(1)).enumerate() {
            let start = self.index(self.row_coords(r));
            out[start..start + w].copy_from_slice(chunk);
        }
        out
    }

    /// Copy the interior of a padded array into an unpadded row-major one.
    pub fn unpad_array<T: Copy>(&self, data: &[T]) -> Vec<T> {
        let w = self.shape[0];
        let rows = self.nodes() / w.max(1);
        let mut out = Vec::with_capacity(self.nodes());
        for r in 0..rows {
            let start = self.index(self.row_coords(r));
            out.extend_from_slice(&data[start..start + w]);
        }
        out
    }

    /// Coordinates (x = 0) of unpadded row number `r`.
    fn row_coords(&self, mut r: usize) -> [usize; D] {
        let mut c = [0usize; D];
        for k in 1..D {
            c[k] = r % self.shape[k];
            r /= self.shape[k];
        }
        c
    }

    /// Padded indices of all interior nodes, in increasing order.
    pub fn interior(&self) -> impl Iterator<Item = usize> + '_ {
        let rows = self.len / self.row_len();
        (0..rows)
            .filter_map(move |q| self.interior_row(q).map(|_| q * self.row_len() + self.pad))
            .flat_map(move |start| start..start + self.shape[0])
    }
}

/// All displacements in `{-r, ..., r}^D`, axis 0 fastest.
pub fn box_offsets<const D: usize>(r: isize) -> Vec<[isize; D]> {
    let side = (2 * r + 1) as usize;
    let count = side.pow(D as u32);
    (0..count)
        .map(|mut n| {
            let mut o = [0isize; D];
            for v in o.iter_mut() {
                *v = (n % side) as isize - r;
                n /= side;
            }
            o
        })
        .collect()
}

/// The 2·D unit displacements ±e_k.
pub fn axis_offsets<const D: usize>() -> Vec<[isize; D]> {
    let mut out = Vec::with_capacity(2 * D);
    for k in 0..D {
        for s in [-1, 1] {
            let mut o = [0isize; D];
            o[k] = s;
            out.push(o);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_and_coords_round_trip() {
        let l = Layout::new([5, 3], 2);
        assert_eq!(l.padded, [9, 7]);
        for y in 0..3 {
            for x in 0..5 {
                let i = l.index([x, y]);
                assert_eq!(l.coords(i), [x as isize, y as isize]);
            }
        }
        assert_eq!(l.offset([1, -1]), 1 - 9);
        assert_eq!(l.interior().count(), 15);
    }

    #[test]
    fn pad_unpad_round_trip() {
        let l = Layout::new([4, 3, 2], 1);
        let data: Vec<u32> = (0..24).collect();
        let p = l.pad_array(&data, 99);
        assert_eq!(p.iter().filter(|&&v| v == 99).count(), l.len - 24);
        assert_eq!(l.unpad_array(&p), data);
        assert_eq!(p[l.index([3, 2, 1])], 23);
    }

    #[test]
    fn box_offsets_cover_the_box() {
        let o = box_offsets::<2>(1);
        assert_eq!(o.len(), 9);
        assert_eq!(o[0], [-1, -1]);
        assert_eq!(o[4], [0, 0]);
        assert_eq!(axis_offsets::<3>().len(), 6);
    }
}
