//! One level of the grid hierarchy: a masked operator in a padded layout.

use rayon::prelude::*;

use super::stencil::Stencil;
use crate::layout::Layout;

/// Rows per rayon task.
const MIN_ROWS: usize = 4;
/// Fixed chunk of the deterministic parallel reductions.
const CHUNK: usize = 1 << 14;

/// Coefficients of a level's operator.
#[derive(Debug, Clone)]
pub(crate) enum Coefs {
    /// The same stencil at every unknown (the finest level).
    Const(Vec<f64>),
    /// One stencil per padded node, `len × offsets` (Galerkin coarse levels).
    Stored(Vec<f64>),
}

/// A symmetric positive definite operator on the unknowns `mask` of `layout`. Every
/// vector is a padded array that is zero away from the unknowns.
#[derive(Debug, Clone)]
pub(crate) struct Level<const D: usize> {
    pub layout: Layout<D>,
    pub mask: Vec<bool>,
    pub unknowns: usize,
    pub coords: Vec<[isize; D]>,
    pub offsets: Vec<isize>,
    pub coefs: Coefs,
    pub dinv: Vec<f64>,
    /// Upper estimate of the largest eigenvalue of D⁻¹A.
    pub lmax: f64,
}

impl<const D: usize> Level<D> {
    /// The constant stencil `stencil` on the unknowns `mask`.
    pub(crate) fn constant(layout: Layout<D>, mask: Vec<bool>, stencil: &Stencil<D>) -> Self {
        let c0 = stencil.centre();
        let dinv = mask
            .iter()
            .map(|&m| if m { 1.0 / c0 } else { 0.0 })
            .collect();
        let lmax = stencil.coefs.iter().map(|c| c.abs()).sum::<f64>() / c0;
        Self {
            unknowns: mask.iter().filter(|&&m| m).count(),
            offsets: stencil.offsets.iter().map(|&o| layout.offset(o)).collect(),
            coords: stencil.offsets.clone(),
            coefs: Coefs::Const(stencil.coefs.clone()),
            layout,
            mask,
            dinv,
            lmax,
        }
    }

    pub(crate) fn stencil_len(&self) -> usize {
        self.offsets.len()
    }

    /// Call `f(j, a_ij)` for every stencil entry of unknown `i`.
    #[inline]
    pub(crate) fn for_each_entry(&self, i: usize, mut f: impl FnMut(usize, f64)) {
        let k = self.offsets.len();
        let coefs: &[f64] = match &self.coefs {
            Coefs::Const(c) => c,
            Coefs::Stored(c) => &c[i * k..(i + 1) * k],
        };
        for (o, &c) in self.offsets.iter().zip(coefs) {
            f((i as isize + o) as usize, c);
        }
    }

    /// `y = b − A x` on the unknowns (with `b = None`: `y = A x`), zero elsewhere.
    pub(crate) fn apply(&self, x: &[f64], b: Option<&[f64]>, y: &mut [f64]) {
        let rl = self.layout.row_len();
        let (pad, w, k) = (self.layout.pad, self.layout.shape[0], self.offsets.len());
        y.par_chunks_mut(rl)
            .enumerate()
            .with_min_len(MIN_ROWS)
            .for_each(|(q, yrow)| {
                if self.layout.interior_row(q).is_none() {
                    return;
                }
                let base = q * rl;
                for xi in pad..pad + w {
                    let i = base + xi;
                    if !self.mask[i] {
                        yrow[xi] = 0.0;
                        continue;
                    }
                    let mut s = 0.0;
                    match &self.coefs {
                        Coefs::Const(c) => {
                            for (o, &c) in self.offsets.iter().zip(c) {
                                s += c * x[(i as isize + o) as usize];
                            }
                        }
                        Coefs::Stored(c) => {
                            for (o, &c) in self.offsets.iter().zip(&c[i * k..(i + 1) * k]) {
                                s += c * x[(i as isize + o) as usize];
                            }
                        }
                    }
                    yrow[xi] = match b {
                        Some(b) => b[i] - s,
                        None => s,
                    };
                }
            });
    }

    /// Chebyshev polynomial smoothing of `A x = b` with Jacobi scaling, `degree`
    /// matrix products, targeting the eigenvalues of D⁻¹A in `[lmax/ratio, lmax]`.
    /// `x` is updated in place (taken as zero when `zero`). The same polynomial is
    /// applied before and after the coarse correction, which keeps the V-cycle
    /// symmetric (a valid CG preconditioner).
    pub(crate) fn smooth(
        &self,
        b: &[f64],
        x: &mut [f64],
        zero: bool,
        s: &mut Scratch,
        degree: usize,
        ratio: f64,
    ) {
        let (lmax, lmin) = (self.lmax, self.lmax / ratio);
        let theta = 0.5 * (lmax + lmin);
        let delta = 0.5 * (lmax - lmin);
        let sigma = theta / delta;
        let mut rho = 1.0 / sigma;
        if zero {
            s.r.copy_from_slice(b);
        } else {
            self.apply(x, Some(b), &mut s.r);
        }
        // d = D⁻¹ r / θ
        zip2(&mut s.d, &s.r, &self.dinv, |d, r, di| *d = r * di / theta);
        for step in 0..degree {
            zip1(x, &s.d, |x, d| *x += d);
            if step + 1 == degree {
                break;
            }
            self.apply(&s.d, None, &mut s.ad);
            let rho_new = 1.0 / (2.0 * sigma - rho);
            let (c1, c2) = (rho_new * rho, 2.0 * rho_new / delta);
            // r -= A d; d = c1 d + c2 D⁻¹ r
            zip3(&mut s.r, &mut s.d, &s.ad, &self.dinv, |r, d, ad, di| {
                *r -= ad;
                *d = c1 * *d + c2 * *r * di;
            });
            rho = rho_new;
        }
    }

    /// Estimate λ_max(D⁻¹A) by power iteration, times a safety factor, capped by the
    /// Gershgorin bound.
    pub(crate) fn estimate_lmax(&mut self, iterations: usize) {
        let mut gersh: f64 = 0.0;
        let k = self.offsets.len();
        if let Coefs::Stored(c) = &self.coefs {
            for i in 0..self.mask.len() {
                if self.mask[i] {
                    let row: f64 = c[i * k..(i + 1) * k].iter().map(|v| v.abs()).sum();
                    gersh = gersh.max(row * self.dinv[i]);
                }
            }
        } else {
            return;
        }
        let mut v: Vec<f64> = (0..self.mask.len())
            .map(|i| {
                if self.mask[i] {
                    // Deterministic pseudo-random start with all signs.
                    let h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
                    h as f64 / (1u64 << 24) as f64 - 0.5
                } else {
                    0.0
                }
            })
            .collect();
        let mut av = vec![0.0; v.len()];
        let mut est = gersh;
        for _ in 0..iterations {
            let n = dot(&v, &v).sqrt();
            if n == 0.0 {
                break;
            }
            self.apply(&v, None, &mut av);
            zip1(&mut av, &self.dinv, |a, d| *a *= d);
            est = dot(&av, &av).sqrt() / n;
            std::mem::swap(&mut v, &mut av);
        }
        self.lmax = (est * 1.15).min(gersh).max(f64::MIN_POSITIVE);
    }
}

/// Work vectors of one level.
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    pub r: Vec<f64>,
    pub d: Vec<f64>,
    pub ad: Vec<f64>,
}

impl Scratch {
    pub(crate) fn new(len: usize) -> Self {
        Self {
            r: vec![0.0; len],
            d: vec![0.0; len],
            ad: vec![0.0; len],
        }
    }
}

/// Deterministic parallel dot product (fixed chunks, partial sums added in order).
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(x, y)| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>())
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// Parallel element-wise `f(a, b)`.
pub(crate) fn zip1(a: &mut [f64], b: &[f64], f: impl Fn(&mut f64, f64) + Sync) {
    a.par_chunks_mut(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .for_each(|(a, b)| a.iter_mut().zip(b).for_each(|(a, &b)| f(a, b)));
}

/// Parallel element-wise `f(a, b, c)`.
pub(crate) fn zip2(a: &mut [f64], b: &[f64], c: &[f64], f: impl Fn(&mut f64, f64, f64) + Sync) {
    a.par_chunks_mut(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .zip(c.par_chunks(CHUNK))
        .for_each(|((a, b), c)| {
            for ((a, &b), &c) in a.iter_mut().zip(b).zip(c) {
                f(a, b, c);
            }
        });
}

/// Parallel element-wise `f(a, b, c, d)`.
pub(crate) fn zip3(
    a: &mut [f64],
    b: &mut [f64],
    c: &[f64],
    d: &[f64],
    f: impl Fn(&mut f64, &mut f64, f64, f64) + Sync,
) {
    a.par_chunks_mut(CHUNK)
        .zip(b.par_chunks_mut(CHUNK))
        .zip(c.par_chunks(CHUNK))
        .zip(d.par_chunks(CHUNK))
        .for_each(|(((a, b), c), d)| {
            for (((a, b), &c), &d) in a.iter_mut().zip(b.iter_mut()).zip(c).zip(d) {
                f(a, b, c, d);
            }
        });
}
