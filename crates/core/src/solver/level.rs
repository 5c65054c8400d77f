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
    /// One stencil per padded node (Galerkin coarse levels).
    Stored(Stored),
}

/// Per-node coefficients of a symmetric operator, half of them stored: the centre and
/// every entry of positive linear offset `o`, entry-major (stored entry `k` of node
/// `i` at `k * len + i`); `a(i, i − o) = a(i − o, i)` is read from node `i − o`.
/// Single precision: coarse levels only precondition, and applying them is bound by
/// memory traffic, which the half storage halves again.
#[derive(Debug, Clone)]
pub(crate) struct Stored {
    /// Linear offset of each stored entry (the centre, 0, first).
    pub offsets: Vec<isize>,
    /// Coefficients, entry-major.
    pub coefs: Vec<f32>,
    /// For every entry `e` of the full stencil: the stored entry and the shift of the
    /// node it is read at (`coef(i, e) = coefs[k * len + i + shift]`).
    pub lookup: Vec<(usize, isize)>,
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
    /// Per padded row: whether it holds an unknown.
    pub active: Vec<bool>,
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
            active: active_rows(&layout, &mask),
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
        for (e, &o) in self.offsets.iter().enumerate() {
            f((i as isize + o) as usize, self.coef(i, e));
        }
    }

    /// Coefficient `e` of node `i`.
    #[inline]
    pub(crate) fn coef(&self, i: usize, e: usize) -> f64 {
        match &self.coefs {
            Coefs::Const(c) => c[e],
            Coefs::Stored(c) => {
                let (k, shift) = c.lookup[e];
                f64::from(c.coefs[k * self.layout.len + (i as isize + shift) as usize])
            }
        }
    }

    /// `y = b − A x` on the unknowns (with `b = None`: `y = A x`), zero elsewhere.
    ///
    /// Row by row, one stencil entry at a time: each entry is a contiguous
    /// multiply-add over the row, which the compiler vectorises.
    pub(crate) fn apply(&self, x: &[f64], b: Option<&[f64]>, y: &mut [f64]) {
        let rl = self.layout.row_len();
        let (pad, w, len) = (self.layout.pad, self.layout.shape[0], self.layout.len);
        y.par_chunks_mut(rl)
            .enumerate()
            .with_min_len(min_rows(rl))
            .for_each(|(q, yrow)| {
                if !self.active[q] {
                    return;
                }
                let base = q * rl + pad;
                let yr = &mut yrow[pad..pad + w];
                match &self.coefs {
                    Coefs::Const(c) => {
                        yr.fill(0.0);
                        for (&c, &o) in c.iter().zip(&self.offsets) {
                            let start = (base as isize + o) as usize;
                            let xs = &x[start..start + w];
                            for (y, &xv) in yr.iter_mut().zip(xs) {
                                *y += c * xv;
                            }
                        }
                    }
                    Coefs::Stored(st) => {
                        // The centre, then each stored entry and its mirror.
                        let c0 = &st.coefs[base..base + w];
                        for ((y, &xv), &cv) in yr.iter_mut().zip(&x[base..base + w]).zip(c0) {
                            *y = f64::from(cv) * xv;
                        }
                        for (k, &o) in st.offsets.iter().enumerate().skip(1) {
                            let (up, down) =
                                ((base as isize + o) as usize, (base as isize - o) as usize);
                            let cs = &st.coefs[k * len + base..k * len + base + w];
                            let cm = &st.coefs[k * len + down..k * len + down + w];
                            let (xu, xd) = (&x[up..up + w], &x[down..down + w]);
                            for ((((y, &a), &b), &u), &d) in
                                yr.iter_mut().zip(cs).zip(cm).zip(xu).zip(xd)
                            {
                                *y += f64::from(a) * u + f64::from(b) * d;
                            }
                        }
                    }
                }
                let m = &self.mask[base..base + w];
                match b {
                    Some(b) => {
                        for ((y, &m), &bv) in yr.iter_mut().zip(m).zip(&b[base..base + w]) {
                            *y = if m { bv - *y } else { 0.0 };
                        }
                    }
                    None => {
                        for (y, &m) in yr.iter_mut().zip(m) {
                            if !m {
                                *y = 0.0;
                            }
                        }
                    }
                }
            });
    }

    /// Chebyshev polynomial smoothing of `A x = b` with Jacobi scaling, `degree`
    /// matrix products, targeting the eigenvalues of D⁻¹A in `[lmax/ratio, lmax]`.
    /// `x` is updated in place (taken as zero when `zero`, and then entirely
    /// overwritten, padding included, so it need not be cleared). The same polynomial is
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
        // d = D⁻¹ r / θ with r = b − A x
        if zero && degree == 1 {
            // Plain damped Jacobi from zero: one pass.
            zip2(x, b, &self.dinv, |x, b, di| *x = b * di / theta);
            return;
        }
        if zero {
            zip2(&mut s.d, b, &self.dinv, |d, b, di| *d = b * di / theta);
            if degree > 1 {
                s.r.copy_from_slice(b);
            }
        } else {
            self.apply(x, Some(b), &mut s.r);
            zip2(&mut s.d, &s.r, &self.dinv, |d, r, di| *d = r * di / theta);
        }
        for step in 0..degree {
            if zero && step == 0 {
                x.copy_from_slice(&s.d);
            } else {
                zip1(x, &s.d, |x, d| *x += d);
            }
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
        if matches!(self.coefs, Coefs::Const(_)) {
            return;
        }
        for i in 0..self.mask.len() {
            if self.mask[i] {
                let row: f64 = (0..self.offsets.len()).map(|e| self.coef(i, e).abs()).sum();
                gersh = gersh.max(row * self.dinv[i]);
            }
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

/// Rows per rayon task for rows of `row_len` nodes: at least [`MIN_ROWS`] and about
/// [`CHUNK`] nodes, so that small coarse levels run without forking.
pub(crate) fn min_rows(row_len: usize) -> usize {
    MIN_ROWS.max(CHUNK / row_len.max(1))
}

/// Per padded row of `layout`: whether it is an interior row holding an unknown.
pub(crate) fn active_rows<const D: usize>(layout: &Layout<D>, mask: &[bool]) -> Vec<bool> {
    let rl = layout.row_len();
    (0..layout.len / rl)
        .map(|q| layout.interior_row(q).is_some() && mask[q * rl..(q + 1) * rl].iter().any(|&m| m))
        .collect()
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

/// The CG update `x += α p`, `r −= α A p`, returning `‖r‖²` (one fused pass,
/// deterministic).
pub(crate) fn cg_update(x: &mut [f64], r: &mut [f64], p: &[f64], ap: &[f64], alpha: f64) -> f64 {
    x.par_chunks_mut(CHUNK)
        .zip(r.par_chunks_mut(CHUNK))
        .zip(p.par_chunks(CHUNK))
        .zip(ap.par_chunks(CHUNK))
        .map(|(((x, r), p), ap)| {
            let mut rr = 0.0;
            for (((x, r), &p), &ap) in x.iter_mut().zip(r.iter_mut()).zip(p).zip(ap) {
                *x += alpha * p;
                *r -= alpha * ap;
                rr += *r * *r;
            }
            rr
        })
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
