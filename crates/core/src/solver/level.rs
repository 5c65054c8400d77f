//! One level of the grid hierarchy: a masked operator in a padded layout.

use rayon::prelude::*;

use super::simd::simd;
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
    /// Per padded node, the class of its stencil row: nodes of one class have the
    /// same coefficients, bit for bit (`u32::MAX` away from the unknowns).
    pub classes: Vec<u32>,
    /// The most common full stencil row, as `(a(i, i + o), a(i, i − o))` for each
    /// stored entry (the centre twice), widened to f64.
    pub uniform: Vec<(f64, f64)>,
    /// Per padded node: its row is [`Stored::uniform`], bit for bit (both halves).
    /// Blocks of such nodes are applied with the coefficients as constants, which
    /// reads no coefficients from memory.
    pub plain: Vec<bool>,
}

impl Stored {
    /// Find the most common stencil row (that of the most common class, taking its
    /// first node's lower half) and the nodes of `mask` whose whole row is it; sets
    /// [`Stored::uniform`] and [`Stored::plain`].
    pub(crate) fn find_uniform(&mut self, mask: &[bool]) {
        let len = mask.len();
        let mut counts: rustc_hash::FxHashMap<u32, usize> = Default::default();
        for (&c, _) in self.classes.iter().zip(mask).filter(|&(_, &m)| m) {
            *counts.entry(c).or_default() += 1;
        }
        // The most common class, the smallest on ties (the same on every run).
        let Some((top, _)) = counts
            .into_iter()
            .max_by_key(|&(c, n)| (n, std::cmp::Reverse(c)))
        else {
            self.uniform.clear();
            self.plain = vec![false; len];
            return;
        };
        let first = (0..len)
            .find(|&i| mask[i] && self.classes[i] == top)
            .expect("a node of the class");
        let (coefs, offsets) = (&self.coefs, &self.offsets);
        let lower = |i: usize, k: usize| coefs[k * len + (i as isize - offsets[k]) as usize];
        self.uniform = (0..offsets.len())
            .map(|k| {
                let upper = coefs[k * len + first];
                (
                    f64::from(upper),
                    f64::from(if k == 0 { upper } else { lower(first, k) }),
                )
            })
            .collect();
        let uniform = &self.uniform;
        self.plain = (0..len)
            .into_par_iter()
            .map(|i| {
                mask[i]
                    && self.classes[i] == top
                    && (1..offsets.len())
                        .all(|k| f64::from(lower(i, k)).to_bits() == uniform[k].1.to_bits())
            })
            .collect();
    }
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
    /// D⁻¹ per padded node (0 away from the unknowns) for stored stencils; empty for
    /// a constant one (see [`Level::diagonal`]).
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
        let lmax = stencil.coefs.iter().map(|c| c.abs()).sum::<f64>() / c0;
        Self {
            unknowns: mask.par_iter().filter(|&&m| m).count(),
            active: active_rows(&layout, &mask),
            offsets: stencil.offsets.iter().map(|&o| layout.offset(o)).collect(),
            coords: stencil.offsets.clone(),
            coefs: Coefs::Const(stencil.coefs.clone()),
            layout,
            mask,
            dinv: Vec::new(),
            lmax,
        }
    }

    /// D⁻¹: one value for a constant stencil, else one per node.
    pub(crate) fn diagonal(&self) -> Diagonal<'_> {
        match &self.coefs {
            Coefs::Const(c) => {
                let centre = self.coords.iter().position(|o| o.iter().all(|&k| k == 0));
                Diagonal::Uniform(1.0 / centre.map_or(0.0, |e| c[e]))
            }
            Coefs::Stored(_) => Diagonal::Nodes(&self.dinv),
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
    pub(crate) fn apply(&self, x: &[f64], b: Option<&[f64]>, y: &mut [f64]) {
        let finish = match b {
            Some(b) => Finish::Residual(b),
            None => Finish::Product,
        };
        self.rows(x, finish, y, |_, _| 0.0);
    }

    /// `y = A x` on the unknowns, zero elsewhere, and `xᵀ A x` from the same pass
    /// (summed per row, the rows in order: the same with any thread count).
    pub(crate) fn apply_dot(&self, x: &[f64], y: &mut [f64]) -> f64 {
        self.rows(x, Finish::Product, y, lanes_dot).iter().sum()
    }

    /// One damped Jacobi sweep `out = x + s D⁻¹ (b − A x)` on the unknowns, zero
    /// elsewhere (`x` must be zero away from the unknowns): the residual, its scaling
    /// and the update in one pass instead of three.
    pub(crate) fn jacobi(&self, x: &[f64], b: &[f64], s: f64, out: &mut [f64]) {
        self.rows(x, Finish::Jacobi { b, s }, out, |_, _| 0.0);
    }

    /// Row by row: `y = A x` and then `finish` on each active row (rows without
    /// unknowns are cleared; the padding columns are never written); returns
    /// `row_value(x row, y row)` of every row (0 for inactive ones), in row order.
    /// The row is computed [`BLOCK`] nodes at a time, each stencil entry a
    /// contiguous multiply-add over the block that the compiler vectorises (with
    /// AVX2 where the CPU has it, see [`super::simd`]); the row stays in the
    /// first-level cache until finished.
    fn rows(
        &self,
        x: &[f64],
        finish: Finish<'_>,
        y: &mut [f64],
        row_value: impl Fn(&[f64], &[f64]) -> f64 + Sync,
    ) -> Vec<f64> {
        let rl = self.layout.row_len();
        let (pad, w, len) = (self.layout.pad, self.layout.shape[0], self.layout.len);
        let diagonal = self.diagonal();
        y.par_chunks_mut(rl)
            .enumerate()
            .with_min_len(min_rows(rl))
            .map(|(q, yrow)| {
                if !self.active[q] {
                    // Cleared, so that vectors kept from a solve with other unknowns
                    // hold nothing stale here.
                    yrow.fill(0.0);
                    return 0.0;
                }
                let base = q * rl + pad;
                let yr = &mut yrow[pad..pad + w];
                let row = RowFinish {
                    m: &self.mask[base..base + w],
                    dinv: diagonal.slice(base, w),
                    x: &x[base..base + w],
                    finish: finish.row(base, w),
                };
                simd!(|| {
                    match &self.coefs {
                        Coefs::Const(c) => {
                            let starts = self.offsets.iter().map(|&o| (base as isize + o) as usize);
                            const_row(c, starts, x, yr, &row);
                        }
                        Coefs::Stored(st) => {
                            stored_row(st, base, len, x, yr);
                            row.finish_all(yr);
                        }
                    }
                    row_value(&x[base..base + w], yr)
                })
            })
            .collect()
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
        x: &mut Vec<f64>,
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
        // d = D⁻¹ r / θ with r = b − A x (a product: no division per node)
        let inv_theta = 1.0 / theta;
        if zero && degree == 1 {
            // Plain damped Jacobi from zero: one pass.
            zip2(x, b, self.diagonal(), |x, b, di| *x = b * di * inv_theta);
            return;
        }
        if !zero && degree == 1 {
            // One damped Jacobi sweep, fused; `s.r` takes the old `x`.
            self.jacobi(x, b, inv_theta, &mut s.r);
            std::mem::swap(x, &mut s.r);
            return;
        }
        // The first term: d = D⁻¹ r / θ and x += d (x = d from zero), in one pass.
        if zero {
            zip4(
                x,
                &mut s.d,
                &mut s.r,
                b,
                self.diagonal(),
                |x, d, r, b, di| {
                    *d = b * di * inv_theta;
                    *r = b;
                    *x = *d;
                },
            );
        } else {
            self.apply(x, Some(b), &mut s.r);
            zip3(x, &mut s.d, &s.r, self.diagonal(), |x, d, r, di| {
                *d = r * di * inv_theta;
                *x += *d;
            });
        }
        // Each further term: r -= A d; d = c1 d + c2 D⁻¹ r; x += d, in one pass.
        for _ in 1..degree {
            self.apply(&s.d, None, &mut s.ad);
            let rho_new = 1.0 / (2.0 * sigma - rho);
            let (c1, c2) = (rho_new * rho, 2.0 * rho_new / delta);
            zip4(
                x,
                &mut s.r,
                &mut s.d,
                &s.ad,
                self.diagonal(),
                |x, r, d, ad, di| {
                    *r -= ad;
                    *d = c1 * *d + c2 * *r * di;
                    *x += *d;
                },
            );
            rho = rho_new;
        }
    }

    /// Estimate λ_max(D⁻¹A) by power iteration, times a safety factor, capped by the
    /// Gershgorin bound.
    pub(crate) fn estimate_lmax(&mut self, iterations: usize) {
        if matches!(self.coefs, Coefs::Const(_)) {
            return;
        }
        let this = &*self;
        // The largest is the same in any order, so with any thread count.
        let gersh = (0..this.mask.len())
            .into_par_iter()
            .filter(|&i| this.mask[i])
            .map(|i| {
                let row: f64 = (0..this.offsets.len()).map(|e| this.coef(i, e).abs()).sum();
                row * this.dinv[i]
            })
            .reduce(|| 0.0, f64::max);
        let mut v: Vec<f64> = (0..this.mask.len())
            .into_par_iter()
            .map(|i| {
                if this.mask[i] {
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
        // ‖v‖² of the next iteration is ‖D⁻¹A v‖² of this one.
        let mut norm2 = dot(&v, &v);
        for _ in 0..iterations {
            let n = norm2.sqrt();
            if n == 0.0 {
                break;
            }
            self.apply(&v, None, &mut av);
            norm2 = scale_dot(&mut av, &self.dinv);
            est = norm2.sqrt() / n;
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
        .into_par_iter()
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
        .map(|(x, y)| simd!(|| lanes_dot(x, y)))
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// Partial sums per reduction: term `k` of a chunk goes into sum `k mod LANES`, so
/// that the adds of a pass vectorise instead of waiting on each other; the result
/// still depends only on the chunking, never on the threads.
const LANES: usize = 4;

#[inline(always)]
fn lanes_total(acc: [f64; LANES]) -> f64 {
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// The CG update `x += α p`, `r −= α A p`, returning `‖r‖²` (one fused pass,
/// deterministic).
pub(crate) fn cg_update(x: &mut [f64], r: &mut [f64], p: &[f64], ap: &[f64], alpha: f64) -> f64 {
    x.par_chunks_mut(CHUNK)
        .zip(r.par_chunks_mut(CHUNK))
        .zip(p.par_chunks(CHUNK))
        .zip(ap.par_chunks(CHUNK))
        .map(|(((x, r), p), ap)| {
            simd!(|| {
                let update = |x: &mut f64, r: &mut f64, p: f64, ap: f64| {
                    *x += alpha * p;
                    *r -= alpha * ap;
                    *r * *r
                };
                let mut acc = [0.0f64; LANES];
                let xs = x.chunks_exact_mut(LANES);
                let rs = r.chunks_exact_mut(LANES);
                let (ps, aps) = (p.chunks_exact(LANES), ap.chunks_exact(LANES));
                let mut tail = 0.0;
                for (((x, r), &p), &ap) in xs
                    .into_remainder()
                    .iter_mut()
                    .zip(rs.into_remainder().iter_mut())
                    .zip(ps.remainder())
                    .zip(aps.remainder())
                {
                    tail += update(x, r, p, ap);
                }
                let (xs, rs) = (x.chunks_exact_mut(LANES), r.chunks_exact_mut(LANES));
                for (((x, r), p), ap) in xs.zip(rs).zip(ps).zip(aps) {
                    for k in 0..LANES {
                        acc[k] += update(&mut x[k], &mut r[k], p[k], ap[k]);
                    }
                }
                lanes_total(acc) + tail
            })
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// What a row pass of [`Level::rows`] makes of `A x`.
#[derive(Clone, Copy)]
enum Finish<'a> {
    /// `A x`.
    Product,
    /// `b − A x`.
    Residual(&'a [f64]),
    /// `x + s D⁻¹ (b − A x)`.
    Jacobi { b: &'a [f64], s: f64 },
}

impl<'a> Finish<'a> {
    fn row(self, base: usize, w: usize) -> Finish<'a> {
        match self {
            Finish::Product => Finish::Product,
            Finish::Residual(b) => Finish::Residual(&b[base..base + w]),
            Finish::Jacobi { b, s } => Finish::Jacobi {
                b: &b[base..base + w],
                s,
            },
        }
    }
}

/// One row's view for [`Finish`]: its mask, D⁻¹ and `x`, and the row of `b`.
struct RowFinish<'a> {
    m: &'a [bool],
    dinv: Diagonal<'a>,
    x: &'a [f64],
    finish: Finish<'a>,
}

impl RowFinish<'_> {
    /// `y_j ← finish(A x)_j` on the row, 0 off the unknowns.
    #[inline(always)]
    fn finish_all(&self, y: &mut [f64]) {
        self.each(y, |_, ax| ax);
    }

    /// For every node `j` of the row: `y_j ← finish(ax(j, y_j))` (0 off the
    /// unknowns).
    #[inline(always)]
    fn each(&self, y: &mut [f64], ax: impl Fn(usize, f64) -> f64) {
        let w = y.len();
        let (m, x) = (&self.m[..w], &self.x[..w]);
        match self.finish {
            Finish::Product => {
                for j in 0..w {
                    y[j] = if m[j] { ax(j, y[j]) } else { 0.0 };
                }
            }
            Finish::Residual(b) => {
                let b = &b[..w];
                for j in 0..w {
                    y[j] = if m[j] { b[j] - ax(j, y[j]) } else { 0.0 };
                }
            }
            Finish::Jacobi { b, s } => {
                let b = &b[..w];
                let r = |j: usize, y: f64| if m[j] { b[j] - ax(j, y) } else { 0.0 };
                match self.dinv {
                    Diagonal::Uniform(d) => {
                        for j in 0..w {
                            y[j] = x[j] + r(j, y[j]) * d * s;
                        }
                    }
                    Diagonal::Nodes(dinv) => {
                        let dinv = &dinv[..w];
                        for j in 0..w {
                            y[j] = x[j] + r(j, y[j]) * dinv[j] * s;
                        }
                    }
                }
            }
        }
    }
}

/// Nodes of a row computed together in registers by the row kernels: every stencil
/// entry is a multiply-add over the block, which the compiler vectorises, and the
/// block's sums stay in registers until all entries are in (one store per node
/// instead of one per entry).
const BLOCK: usize = 16;

/// `y = finish(Σ_e c_e x[start_e ..])` over one row: the entries in order for each
/// node (so the same sums, bit for bit, as one pass per entry), [`BLOCK`] nodes at a
/// time.
#[inline(always)]
fn const_row(
    c: &[f64],
    starts: impl Iterator<Item = usize> + Clone,
    x: &[f64],
    y: &mut [f64],
    row: &RowFinish<'_>,
) {
    let w = y.len();
    let mut j = 0;
    while j + BLOCK <= w {
        let mut acc = [0.0f64; BLOCK];
        let mut entries = starts.clone().zip(c);
        if let Some((s, &c)) = entries.next() {
            let xs: &[f64; BLOCK] = x[s + j..s + j + BLOCK].try_into().expect("a block");
            for k in 0..BLOCK {
                acc[k] = c * xs[k];
            }
        }
        for (s, &c) in entries {
            let xs: &[f64; BLOCK] = x[s + j..s + j + BLOCK].try_into().expect("a block");
            for k in 0..BLOCK {
                acc[k] += c * xs[k];
            }
        }
        y[j..j + BLOCK].copy_from_slice(&acc);
        j += BLOCK;
    }
    // The rest of the row, one entry at a time.
    let tail = &mut y[j..];
    let mut entries = starts.zip(c);
    if let Some((s, &c)) = entries.next() {
        for (y, &xv) in tail.iter_mut().zip(&x[s + j..]) {
            *y = c * xv;
        }
    }
    for (s, &c) in entries {
        for (y, &xv) in tail.iter_mut().zip(&x[s + j..]) {
            *y += c * xv;
        }
    }
    row.finish_all(y);
}

/// `y = A x` over the row from padded node `base` (`y.len()` nodes) for stored
/// coefficients: the centre, then each stored entry and its mirror, [`BLOCK`] nodes
/// at a time (the same sums, bit for bit, as one pass per entry).
#[inline(always)]
fn stored_row(st: &Stored, base: usize, len: usize, x: &[f64], y: &mut [f64]) {
    let w = y.len();
    let node = |k: usize, j: usize, o: isize| k * len + (base as isize + o) as usize + j;
    let mut j = 0;
    while j + BLOCK <= w {
        let mut acc = [0.0f64; BLOCK];
        if st.plain[base + j..base + j + BLOCK].iter().all(|&p| p) {
            // Every node of the block has the common row: the same sums with the
            // coefficients as constants.
            let x0: &[f64; BLOCK] = x[base + j..base + j + BLOCK].try_into().expect("a block");
            let c0 = st.uniform[0].0;
            for k in 0..BLOCK {
                acc[k] = c0 * x0[k];
            }
            for (&o, &(a, b)) in st.offsets.iter().zip(&st.uniform).skip(1) {
                let (xu, xd) = (node(0, j, o), node(0, j, -o));
                let u: &[f64; BLOCK] = x[xu..xu + BLOCK].try_into().expect("a block");
                let d: &[f64; BLOCK] = x[xd..xd + BLOCK].try_into().expect("a block");
                for k in 0..BLOCK {
                    acc[k] += a * u[k] + b * d[k];
                }
            }
            y[j..j + BLOCK].copy_from_slice(&acc);
            j += BLOCK;
            continue;
        }
        let c0: &[f32; BLOCK] = st.coefs[base + j..base + j + BLOCK]
            .try_into()
            .expect("a block");
        let x0: &[f64; BLOCK] = x[base + j..base + j + BLOCK].try_into().expect("a block");
        for k in 0..BLOCK {
            acc[k] = f64::from(c0[k]) * x0[k];
        }
        for (e, &o) in st.offsets.iter().enumerate().skip(1) {
            let (cu, cd) = (node(e, j, 0), node(e, j, -o));
            let (xu, xd) = (node(0, j, o), node(0, j, -o));
            let a: &[f32; BLOCK] = st.coefs[cu..cu + BLOCK].try_into().expect("a block");
            let b: &[f32; BLOCK] = st.coefs[cd..cd + BLOCK].try_into().expect("a block");
            let u: &[f64; BLOCK] = x[xu..xu + BLOCK].try_into().expect("a block");
            let d: &[f64; BLOCK] = x[xd..xd + BLOCK].try_into().expect("a block");
            for k in 0..BLOCK {
                acc[k] += f64::from(a[k]) * u[k] + f64::from(b[k]) * d[k];
            }
        }
        y[j..j + BLOCK].copy_from_slice(&acc);
        j += BLOCK;
    }
    // The rest of the row, one entry at a time.
    let tail = &mut y[j..];
    for ((y, &xv), &cv) in tail
        .iter_mut()
        .zip(&x[base + j..])
        .zip(&st.coefs[base + j..])
    {
        *y = f64::from(cv) * xv;
    }
    for (e, &o) in st.offsets.iter().enumerate().skip(1) {
        let (cu, cd) = (node(e, j, 0), node(e, j, -o));
        let (xu, xd) = (node(0, j, o), node(0, j, -o));
        let n = tail.len();
        let (cs, cm) = (&st.coefs[cu..cu + n], &st.coefs[cd..cd + n]);
        let (us, ds) = (&x[xu..xu + n], &x[xd..xd + n]);
        for ((((y, &a), &b), &u), &d) in tail.iter_mut().zip(cs).zip(cm).zip(us).zip(ds) {
            *y += f64::from(a) * u + f64::from(b) * d;
        }
    }
}

/// `Σ x_j y_j` in [`LANES`] partial sums.
#[inline(always)]
fn lanes_dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; LANES];
    let (xs, ys) = (x.chunks_exact(LANES), y.chunks_exact(LANES));
    let tail: f64 = xs
        .remainder()
        .iter()
        .zip(ys.remainder())
        .map(|(p, q)| p * q)
        .sum();
    for (x, y) in xs.zip(ys) {
        for k in 0..LANES {
            acc[k] += x[k] * y[k];
        }
    }
    lanes_total(acc) + tail
}

/// `a *= d` element-wise, returning the new `aᵀa`: one pass, summed as [`dot`]
/// sums (the same value, bit for bit).
fn scale_dot(a: &mut [f64], d: &[f64]) -> f64 {
    a.par_chunks_mut(CHUNK)
        .zip(d.par_chunks(CHUNK))
        .map(|(a, d)| {
            simd!(|| {
                a.iter_mut().zip(d).for_each(|(a, &d)| *a *= d);
                lanes_dot(a, a)
            })
        })
        .collect::<Vec<f64>>()
        .iter()
        .sum()
}

/// Parallel element-wise `f(a, b)`.
pub(crate) fn zip1(a: &mut [f64], b: &[f64], f: impl Fn(&mut f64, f64) + Sync) {
    a.par_chunks_mut(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .for_each(|(a, b)| simd!(|| a.iter_mut().zip(b).for_each(|(a, &b)| f(a, b))));
}

/// D⁻¹ of a level ([`Level::diagonal`]).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Diagonal<'a> {
    /// One value on every unknown (a constant stencil). Applied everywhere: the
    /// vectors it scales are zero away from the unknowns, so the products there stay
    /// zero, as with an explicit 0.
    Uniform(f64),
    /// One value per padded node.
    Nodes(&'a [f64]),
}

impl<'a> Diagonal<'a> {
    /// The `w` values from node `start` on.
    fn slice(self, start: usize, w: usize) -> Self {
        match self {
            Self::Uniform(d) => Self::Uniform(d),
            Self::Nodes(d) => Self::Nodes(&d[start..start + w]),
        }
    }
}

/// Parallel element-wise `f(a, b, dinv)`.
pub(crate) fn zip2(
    a: &mut [f64],
    b: &[f64],
    dinv: Diagonal<'_>,
    f: impl Fn(&mut f64, f64, f64) + Sync,
) {
    let chunks = a.par_chunks_mut(CHUNK).zip(b.par_chunks(CHUNK));
    match dinv {
        Diagonal::Uniform(c) => chunks.for_each(|(a, b)| {
            simd!(|| {
                for (a, &b) in a.iter_mut().zip(b) {
                    f(a, b, c);
                }
            })
        }),
        Diagonal::Nodes(c) => chunks.zip(c.par_chunks(CHUNK)).for_each(|((a, b), c)| {
            simd!(|| {
                for ((a, &b), &c) in a.iter_mut().zip(b).zip(c) {
                    f(a, b, c);
                }
            })
        }),
    }
}

/// Parallel element-wise `f(a, b, c, dinv)`.
pub(crate) fn zip3(
    a: &mut [f64],
    b: &mut [f64],
    c: &[f64],
    dinv: Diagonal<'_>,
    f: impl Fn(&mut f64, &mut f64, f64, f64) + Sync,
) {
    let chunks = a
        .par_chunks_mut(CHUNK)
        .zip(b.par_chunks_mut(CHUNK))
        .zip(c.par_chunks(CHUNK));
    match dinv {
        Diagonal::Uniform(d) => chunks.for_each(|((a, b), c)| {
            simd!(|| {
                for ((a, b), &c) in a.iter_mut().zip(b.iter_mut()).zip(c) {
                    f(a, b, c, d);
                }
            })
        }),
        Diagonal::Nodes(d) => chunks
            .zip(d.par_chunks(CHUNK))
            .for_each(|(((a, b), c), d)| {
                simd!(|| {
                    for (((a, b), &c), &d) in a.iter_mut().zip(b.iter_mut()).zip(c).zip(d) {
                        f(a, b, c, d);
                    }
                })
            }),
    }
}

/// Parallel element-wise `f(a, b, c, d, dinv)`.
pub(crate) fn zip4(
    a: &mut [f64],
    b: &mut [f64],
    c: &mut [f64],
    d: &[f64],
    dinv: Diagonal<'_>,
    f: impl Fn(&mut f64, &mut f64, &mut f64, f64, f64) + Sync,
) {
    let chunks = a
        .par_chunks_mut(CHUNK)
        .zip(b.par_chunks_mut(CHUNK))
        .zip(c.par_chunks_mut(CHUNK))
        .zip(d.par_chunks(CHUNK));
    match dinv {
        Diagonal::Uniform(e) => chunks.for_each(|(((a, b), c), d)| {
            simd!(|| {
                for (((a, b), c), &d) in a.iter_mut().zip(b.iter_mut()).zip(c.iter_mut()).zip(d) {
                    f(a, b, c, d, e);
                }
            })
        }),
        Diagonal::Nodes(e) => chunks
            .zip(e.par_chunks(CHUNK))
            .for_each(|((((a, b), c), d), e)| {
                simd!(|| {
                    for ((((a, b), c), &d), &e) in a
                        .iter_mut()
                        .zip(b.iter_mut())
                        .zip(c.iter_mut())
                        .zip(d)
                        .zip(e)
                    {
                        f(a, b, c, d, e);
                    }
                })
            }),
    }
}
