//! Geometric multigrid on the masked grid, used as the preconditioner of conjugate
//! gradients.
//!
//! * Coarsening: vertex-centred, factor 2 per axis; coarse node `I` exists when the
//!   fine node `2I` is an unknown.
//! * Transfer: multilinear prolongation `P` (weights 1, ½, ¼, ... by parity),
//!   restriction `Pᵀ`. Prolongation writes only on the fine unknowns, so Dirichlet
//!   nodes, walls and unreachable pockets are never touched.
//! * Coarse operators: Galerkin `Pᵀ A P`, stored per node as a `(2r+1)^D` stencil.
//!   This keeps the coarse problems faithful to the fine geometry however thin the
//!   channels, for the harmonic and the biharmonic operator alike.
//! * Smoother: Chebyshev–Jacobi (parallel, deterministic, symmetric).
//! * Coarsest level: sparse Cholesky (faer).
//!
//! The hierarchy is built once per map from the target-independent unknowns (all
//! nodes deep enough not to carry boundary values); a solve for a particular target
//! only masks the finest level, so moving the target costs one distance pass and a
//! few CG iterations.

use rayon::prelude::*;
use rustc_hash::FxHashMap;

use super::direct::DirectSolver;
use super::level::{Coefs, Level, Scratch, Stored, active_rows, cg_update, dot, min_rows, zip1};
use super::simd::simd;
use crate::error::CoreError;
use crate::layout::{Layout, box_offsets};

/// Stop coarsening below this many unknowns.
const COARSEST: usize = 1200;
/// Power iterations for λ_max on coarse levels.
const POWER_ITERATIONS: usize = 10;

/// Smoother settings for a family of operators.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Smoothing {
    pub degree: usize,
    pub ratio: f64,
    /// Coarse corrections per level: 1 = V-cycle, 2 = W-cycle.
    pub cycles: usize,
    /// The same for a re-solve from a warm start ([`Hierarchy::pcg`] with
    /// `warm`): it needs fewer iterations, so cheaper cycles can pay even where more
    /// of them are needed (the biharmonic operator on a 512² map: 16 V-cycles are
    /// faster than 11 W-cycles, where a full solve takes 41 against 27).
    pub warm_cycles: usize,
}

/// Coarse levels and the coarsest factorisation of one operator on one map.
pub(crate) struct Hierarchy<const D: usize> {
    coarse: Vec<Level<D>>,
    bottom: DirectSolver,
    smoothing: Smoothing,
    /// The work vectors of the last solve, kept for the next one (the iterations of
    /// a re-solve for a moved target then allocate nothing); a solve that finds them
    /// taken by another thread makes its own.
    spare: std::sync::Mutex<Option<Work>>,
}

/// Outcome of a PCG solve.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Convergence {
    pub iterations: usize,
    pub residual: f64,
}

impl<const D: usize> Hierarchy<D> {
    /// Build the hierarchy below `fine` (whose mask must be a superset of every
    /// later solve's unknowns). Returns `None` when `fine` is small enough to be
    /// factorised directly.
    pub(crate) fn build(fine: &Level<D>, smoothing: Smoothing) -> Result<Option<Self>, CoreError> {
        if fine.unknowns <= COARSEST {
            return Ok(None);
        }
        let mut coarse: Vec<Level<D>> = Vec::new();
        loop {
            let prev = coarse.last().unwrap_or(fine);
            let next = galerkin(prev);
            let done = next.unknowns <= COARSEST
                || next.layout.shape.iter().all(|&n| n <= 3)
                || next.unknowns * 2 > prev.unknowns;
            coarse.push(next);
            if done {
                break;
            }
        }
        let last = coarse.len() - 1;
        for level in &mut coarse[..last] {
            level.estimate_lmax(POWER_ITERATIONS);
        }
        let bottom = DirectSolver::new(&coarse[last])?;
        Ok(Some(Self {
            coarse,
            bottom,
            smoothing,
            spare: std::sync::Mutex::new(None),
        }))
    }

    /// Number of levels including the finest.
    pub(crate) fn levels(&self) -> usize {
        self.coarse.len() + 1
    }

    /// Unknowns of the coarsest level.
    pub(crate) fn coarsest_unknowns(&self) -> usize {
        self.bottom.len()
    }

    /// Solve `A x = b` on `fine` by multigrid-preconditioned CG, from the initial
    /// guess in `x`, until `‖b − A x‖ ≤ tol ‖b‖`; `warm` says that `x` is a warm
    /// start (with the cycles of [`Smoothing::warm_cycles`]).
    pub(crate) fn pcg(
        &self,
        fine: &Level<D>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iterations: usize,
        warm: bool,
    ) -> Convergence {
        let cycles = if warm {
            self.smoothing.warm_cycles
        } else {
            self.smoothing.cycles
        };
        let n = b.len();
        let spare = self.spare.lock().ok().and_then(|mut s| s.take());
        let mut work = match spare {
            Some(w) if w.fine.r.len() == n => w,
            _ => Work::new(fine, &self.coarse),
        };
        work.cycles = cycles;
        let c = self.pcg_with(fine, b, x, tol, max_iterations, &mut work);
        if let Ok(mut s) = self.spare.lock() {
            *s = Some(work);
        }
        c
    }

    fn pcg_with(
        &self,
        fine: &Level<D>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iterations: usize,
        work: &mut Work,
    ) -> Convergence {
        let bnorm = dot(b, b).sqrt();
        let Work { r, z, p, ap, .. } = work;
        fine.apply(x, Some(b), r);
        if bnorm == 0.0 {
            // The solution is zero (whatever the initial guess).
            x.fill(0.0);
            return Convergence {
                iterations: 0,
                residual: 0.0,
            };
        }
        let (mut r, mut z, mut p, mut ap) = (
            std::mem::take(r),
            std::mem::take(z),
            std::mem::take(p),
            std::mem::take(ap),
        );
        self.vcycle(fine, &r, &mut z, work);
        p.copy_from_slice(&z);
        let mut rz = dot(&r, &z);
        let mut iterations = 0;
        let mut rnorm = dot(&r, &r).sqrt();
        while rnorm > tol * bnorm && iterations < max_iterations {
            let pap = fine.apply_dot(&p, &mut ap);
            if pap <= 0.0 || !pap.is_finite() {
                break;
            }
            let alpha = rz / pap;
            rnorm = cg_update(x, &mut r, &p, &ap, alpha).sqrt();
            iterations += 1;
            if rnorm <= tol * bnorm {
                break;
            }
            self.vcycle(fine, &r, &mut z, work);
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            zip1(&mut p, &z, |p, z| *p = z + beta * *p);
        }
        // Report the true residual, not the recurrence's.
        fine.apply(x, Some(b), &mut r);
        let residual = dot(&r, &r).sqrt() / bnorm;
        (work.r, work.z, work.p, work.ap) = (r, z, p, ap);
        Convergence {
            iterations,
            residual,
        }
    }

    /// One cycle (`work.cycles` coarse corrections per level): `z ≈ A⁻¹ r` on the
    /// finest level.
    fn vcycle(&self, fine: &Level<D>, r: &[f64], z: &mut Vec<f64>, work: &mut Work) {
        let Smoothing { degree, ratio, .. } = self.smoothing;
        fine.smooth(r, z, true, &mut work.fine, degree, ratio);
        fine.apply(z, Some(r), &mut work.fine.r);
        let residual = std::mem::take(&mut work.fine.r);
        self.descend(0, fine, &residual, work);
        work.fine.r = residual;
        prolong_add(fine, &self.coarse[0], &work.levels[0].x, z);
        fine.smooth(r, z, false, &mut work.fine, degree, ratio);
    }

    /// Solve the coarse problem on level `l` (0 = first coarse level) for the
    /// residual `rf` of the level above it, leaving the result in `work.levels[l].x`.
    fn descend(&self, l: usize, above: &Level<D>, rf: &[f64], work: &mut Work) {
        let Smoothing { degree, ratio, .. } = self.smoothing;
        let cycles = work.cycles;
        let level = &self.coarse[l];
        {
            let w = &mut work.levels[l];
            restrict(above, level, rf, &mut w.b);
        }
        // No clearing of `w.x`: the coarsest solve overwrites every unknown (and
        // nothing else is ever written there), and the zero-start smoothing below
        // overwrites the whole vector.
        if l + 1 == self.coarse.len() {
            let w = &mut work.levels[l];
            self.bottom.solve(&w.b, &mut w.x);
            return;
        }
        {
            let w = &mut work.levels[l];
            level.smooth(&w.b, &mut w.x, true, &mut w.s, degree, ratio);
        }
        for _ in 0..cycles {
            {
                let w = &mut work.levels[l];
                level.apply(&w.x, Some(&w.b), &mut w.s.r);
            }
            let residual = std::mem::take(&mut work.levels[l].s.r);
            self.descend(l + 1, level, &residual, work);
            work.levels[l].s.r = residual;
            let (head, tail) = work.levels.split_at_mut(l + 1);
            prolong_add(level, &self.coarse[l + 1], &tail[0].x, &mut head[l].x);
        }
        let w = &mut work.levels[l];
        level.smooth(&w.b, &mut w.x, false, &mut w.s, degree, ratio);
    }
}

/// Work vectors of a solve.
struct Work {
    /// The CG vectors.
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    ap: Vec<f64>,
    fine: Scratch,
    levels: Vec<CoarseWork>,
    /// Coarse corrections per level in this solve's cycles.
    cycles: usize,
}

struct CoarseWork {
    b: Vec<f64>,
    x: Vec<f64>,
    s: Scratch,
}

impl Work {
    fn new<const D: usize>(fine: &Level<D>, coarse: &[Level<D>]) -> Self {
        let n = fine.layout.len;
        Self {
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            ap: vec![0.0; n],
            fine: Scratch::new(n),
            levels: coarse
                .iter()
                .map(|l| CoarseWork {
                    b: vec![0.0; l.layout.len],
                    x: vec![0.0; l.layout.len],
                    s: Scratch::new(l.layout.len),
                })
                .collect(),
            cycles: 1,
        }
    }
}

/// Fine padded index of the node `2·c` where `c` are the coarse coordinates of row
/// `q` of `coarse` at x = 0.
fn fine_row_base<const D: usize>(fine: &Layout<D>, row: [usize; D]) -> usize {
    let mut c = [0isize; D];
    for k in 1..D {
        c[k] = 2 * row[k] as isize;
    }
    fine.index_signed(c)
}

/// The children `2I + o` of a coarse node with their prolongation weights.
fn children<const D: usize>(fine: &Layout<D>) -> Vec<([isize; D], isize, f64)> {
    box_offsets::<D>(1)
        .into_iter()
        .map(|o| {
            let w = o.iter().map(|&c| if c == 0 { 1.0 } else { 0.5 }).product();
            (o, fine.offset(o), w)
        })
        .collect()
}

/// The parents of a fine node at relative fine coordinates `s` (relative to `2I`),
/// as coarse displacements from `I` with weights.
fn parents<const D: usize>(s: [isize; D]) -> Vec<([isize; D], f64)> {
    let mut out = vec![([0isize; D], 1.0)];
    for k in 0..D {
        let mut next = Vec::with_capacity(out.len() * 2);
        for (c, w) in out {
            if s[k] % 2 == 0 {
                let mut c = c;
                c[k] = s[k] / 2;
                next.push((c, w));
            } else {
                for p in [(s[k] - 1) / 2, (s[k] + 1) / 2] {
                    let mut c = c;
                    c[k] = p;
                    next.push((c, w * 0.5));
                }
            }
        }
        out = next;
    }
    out
}

/// The fine rows (axes ≥ 1) below coarse row `c` that the restriction reads: the
/// rows `2c + o` for `o ∈ {-1, 0, 1}^(D-1)`, each as the fine index of its node
/// x = 0, with the product of its weights (1 on an even offset, ½ on an odd one).
fn restriction_rows<const D: usize>(fine: &Layout<D>, c: [usize; D]) -> Vec<(usize, f64)> {
    let base = fine_row_base(fine, c);
    box_offsets::<D>(1)
        .into_iter()
        .filter(|o| o[0] == 0)
        .map(|o| {
            let w = o.iter().map(|&c| if c == 0 { 1.0 } else { 0.5 }).product();
            ((base as isize + fine.offset(o)) as usize, w)
        })
        .collect()
}

/// `b_c = Pᵀ r_f` on the coarse unknowns, row by row: each fine row below a coarse
/// row is restricted along x (weights ½, 1, ½) and added with its row weight.
fn restrict<const D: usize>(fine: &Level<D>, coarse: &Level<D>, rf: &[f64], bc: &mut [f64]) {
    let cl = &coarse.layout;
    let rl = cl.row_len();
    let (pad, w) = (cl.pad, cl.shape[0]);
    bc.par_chunks_mut(rl)
        .enumerate()
        .with_min_len(min_rows(rl))
        .for_each(|(q, row)| {
            let Some(c) = cl.interior_row(q) else { return };
            let out = &mut row[pad..pad + w];
            out.fill(0.0);
            let m = &coarse.mask[q * rl + pad..q * rl + pad + w];
            let rows = restriction_rows(&fine.layout, c);
            simd!(|| {
                for (fbase, wr) in rows {
                    // Fine nodes 2·xi − 1 ..= 2·xi + 1 of this row for every coarse xi.
                    let f = &rf[fbase - 1..fbase + 2 * w];
                    for (xi, o) in out.iter_mut().enumerate() {
                        let t = &f[2 * xi..2 * xi + 3];
                        *o += wr * (0.5 * t[0] + t[1] + 0.5 * t[2]);
                    }
                }
                for (o, &m) in out.iter_mut().zip(m) {
                    *o = if m { *o } else { 0.0 };
                }
            })
        });
}

/// `x_f += P x_c` on the fine unknowns, row by row: the parent coarse rows are
/// combined with their weights, then interpolated along x.
fn prolong_add<const D: usize>(fine: &Level<D>, coarse: &Level<D>, xc: &[f64], xf: &mut [f64]) {
    let fl = &fine.layout;
    let rl = fl.row_len();
    let (pad, w) = (fl.pad, fl.shape[0]);
    // Coarse nodes 0 ..= w/2 of a row (the last one may be padding, which is zero).
    let cw = w / 2 + 1;
    xf.par_chunks_mut(rl)
        .enumerate()
        .with_min_len(min_rows(rl))
        .for_each_init(
            || vec![0.0; cw],
            |t, (q, row)| {
                let Some(c) = fl.interior_row(q) else { return };
                // Parent rows (axes ≥ 1) with weights.
                let mut rows = vec![([0isize; D], 1.0)];
                for k in 1..D {
                    let ck = c[k] as isize;
                    let mut next = Vec::with_capacity(rows.len() * 2);
                    for (p, w) in rows {
                        if ck % 2 == 0 {
                            let mut p = p;
                            p[k] = ck / 2;
                            next.push((p, w));
                        } else {
                            for v in [ck / 2, ck / 2 + 1] {
                                let mut p = p;
                                p[k] = v;
                                next.push((p, w * 0.5));
                            }
                        }
                    }
                    rows = next;
                }
                let out = &mut row[pad..pad + w];
                let m = &fine.mask[q * rl + pad..q * rl + pad + w];
                simd!(|| {
                    t.fill(0.0);
                    for (p, wr) in rows {
                        let b = coarse.layout.index_signed(p);
                        for (t, &x) in t.iter_mut().zip(&xc[b..b + cw]) {
                            *t += wr * x;
                        }
                    }
                    for (xi, (o, &m)) in out.iter_mut().zip(m).enumerate() {
                        let h = xi / 2;
                        let v = if xi % 2 == 0 {
                            t[h]
                        } else {
                            0.5 * (t[h] + t[h + 1])
                        };
                        *o += if m { v } else { 0.0 };
                    }
                })
            },
        );
}

/// What decides the coarse stencil of a node (see [`Neighbourhood`]): which nearby
/// fine and coarse nodes are unknowns (`u128`, a bit each) or, on a fine level of
/// stored stencils, which coarse nodes are and the class of each nearby fine node's
/// stencil row ([`Stored::classes`]; `N` of them).
type ClassKey<const N: usize> = (u128, [u32; N]);

/// The nodes that decide a coarse stencil from a fine stencil of radius `rf`: the
/// fine nodes within `rf + 1` of the child `2I` (the children and every node their
/// stencils reach; a stored stencil's lower half is read from those nodes) and the
/// coarse nodes of the coarse stencil. Both are boxes, kept as the linear offset of
/// the first node of each of their rows along x.
struct Neighbourhood {
    fine_rows: Vec<isize>,
    fine_side: usize,
    coarse_rows: Vec<isize>,
    coarse_side: usize,
    /// Whether the fine stencils are stored per node (then the key names the class of
    /// every fine node; else only which are unknowns).
    classes: bool,
}

impl Neighbourhood {
    /// `None` when the pattern does not fit a key; `rc` is the radius of
    /// the coarse stencil.
    fn new<const D: usize>(fine: &Level<D>, cl: &Layout<D>, rf: isize, rc: isize) -> Option<Self> {
        let rows = |layout: &Layout<D>, r: isize| -> (Vec<isize>, usize) {
            let side = (2 * r + 1) as usize;
            let rows = box_offsets::<D>(r)
                .chunks(side)
                .map(|row| layout.offset(row[0]))
                .collect();
            (rows, side)
        };
        let (fine_rows, fine_side) = rows(&fine.layout, rf + 1);
        let (coarse_rows, coarse_side) = rows(cl, rc);
        let (nf, nc) = (fine_rows.len() * fine_side, coarse_rows.len() * coarse_side);
        let classes = matches!(fine.coefs, Coefs::Stored(_));
        // The stored case names the classes of planar boxes of radius 2 or 3.
        let fits = fine_side <= 8
            && coarse_side <= 8
            && if classes {
                matches!(nf, 25 | 49) && nc <= 128
            } else {
                nf + nc <= 128
            };
        fits.then_some(Self {
            fine_rows,
            fine_side,
            coarse_rows,
            coarse_side,
            classes,
        })
    }

    /// Which nearby nodes of coarse node `ci` (whose child `2I` is `f0`) are
    /// unknowns: the fine ones (unless the key names classes), then the coarse ones.
    fn unknowns<const D: usize>(
        &self,
        fine: &Level<D>,
        coarse_mask: &[bool],
        ci: usize,
        f0: isize,
    ) -> u128 {
        let mut key = 0u128;
        let mut bit = 0;
        let mut add = |mask: &[bool], start: isize, side: usize| {
            key |= u128::from(pack(mask, start as usize, side)) << bit;
            bit += side;
        };
        if !self.classes {
            for &o in &self.fine_rows {
                add(&fine.mask, f0 + o, self.fine_side);
            }
        }
        for &o in &self.coarse_rows {
            add(coarse_mask, ci as isize + o, self.coarse_side);
        }
        key
    }

    /// The pattern of coarse node `ci` over a fine level of stored stencils, whose
    /// box holds `N` fine nodes.
    fn class_key<const D: usize, const N: usize>(
        &self,
        fine: &Level<D>,
        coarse_mask: &[bool],
        ci: usize,
        f0: isize,
    ) -> ClassKey<N> {
        let mut classes = [0; N];
        let Coefs::Stored(stored) = &fine.coefs else {
            unreachable!("class keys are made over stored stencils only");
        };
        let side = self.fine_side;
        for (out, &o) in classes.chunks_mut(side).zip(&self.fine_rows) {
            let start = (f0 + o) as usize;
            out.copy_from_slice(&stored.classes[start..start + side]);
        }
        (self.unknowns(fine, coarse_mask, ci, f0), classes)
    }
}

/// The flags `mask[start..start + n]` (1 ≤ n ≤ 8) as the low bits of a byte.
#[inline]
fn pack(mask: &[bool], start: usize, n: usize) -> u8 {
    debug_assert!((1..=8).contains(&n));
    match mask.get(start..start + 8) {
        Some(window) => {
            // Eight flags as the bytes of a word (0 or 1 each), the ones past `n`
            // cleared; the product gathers byte j's low bit into bit 56 + j.
            let bytes: [u8; 8] = bytemuck::cast_slice::<bool, u8>(window)
                .try_into()
                .expect("eight flags");
            let keep = u64::MAX >> (8 * (8 - n));
            let word = u64::from_le_bytes(bytes) & keep;
            (word.wrapping_mul(0x0102_0408_1020_4080) >> 56) as u8
        }
        None => mask[start..start + n]
            .iter()
            .enumerate()
            .fold(0, |b, (j, &m)| b | (u8::from(m) << j)),
    }
}

/// The coarse stencils of a level, node-major: per stencil class (`table`, with
/// `class` per node, `u32::MAX` away from the unknowns), or per node.
enum CoarseRows {
    Classes { table: Vec<f64>, class: Vec<u32> },
    Nodes(Vec<f64>),
}

impl CoarseRows {
    /// Entry `e` of node `i`'s stencil of `kc` entries (0 away from the unknowns).
    #[inline]
    fn get(&self, i: usize, e: usize, kc: usize) -> f64 {
        match self {
            Self::Classes { table, class } => match class[i] {
                u32::MAX => 0.0,
                c => table[c as usize * kc + e],
            },
            Self::Nodes(coefs) => coefs[i * kc + e],
        }
    }
}

/// The Galerkin coarse level `Pᵀ A P` of `fine`.
pub(crate) fn galerkin<const D: usize>(fine: &Level<D>) -> Level<D> {
    galerkin_by(fine, true)
}

/// The coarse unknowns under `fine` in the coarse layout `cl`: node `I` where the
/// fine node `2I` is an unknown.
fn coarse_mask<const D: usize>(fine: &Level<D>, cl: &Layout<D>) -> Vec<bool> {
    let fl = &fine.layout;
    let rl = cl.row_len();
    let mut mask = vec![false; cl.len];
    mask.par_chunks_mut(rl).enumerate().for_each(|(q, row)| {
        if let Some(c) = cl.interior_row(q) {
            let base = fine_row_base(fl, c);
            for (xi, m) in row[cl.pad..cl.pad + cl.shape[0]].iter_mut().enumerate() {
                *m = fine.mask[base + 2 * xi];
            }
        }
    });
    mask
}

/// [`galerkin`], computing the stencil of each pattern ([`ClassKey`]) once when
/// `patterns` (else node by node; the result is the same, bit for bit).
fn galerkin_by<const D: usize>(fine: &Level<D>, patterns: bool) -> Level<D> {
    let fl = &fine.layout;
    let shape = fl.shape.map(|n| n.div_ceil(2));
    let cl = Layout::new(shape, fl.pad);
    let mask = coarse_mask(fine, &cl);
    let rf = fine
        .coords
        .iter()
        .flat_map(|o| o.iter().map(|c| c.abs()))
        .max()
        .unwrap_or(0);
    let rc = (1 + rf + 1) / 2;
    let ccoords = box_offsets::<D>(rc);
    let coffsets: Vec<isize> = ccoords.iter().map(|&o| cl.offset(o)).collect();
    let kc = ccoords.len();
    let kids = children(fl);
    // table[child][entry] = [(coarse stencil index, weight)]
    let table: Vec<Vec<Vec<(usize, f64)>>> = kids
        .iter()
        .map(|(o, _, wo)| {
            fine.coords
                .iter()
                .map(|e| {
                    let mut s = *o;
                    for k in 0..D {
                        s[k] += e[k];
                    }
                    parents(s)
                        .into_iter()
                        .map(|(c, w)| {
                            let idx = ccoords
                                .iter()
                                .position(|x| *x == c)
                                .expect("coarse stencil covers the product");
                            (idx, wo * w)
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    // Flattened: the pairs of child `ki` and fine entry `e` are
    // `pairs[starts[ki * ne + e]..starts[ki * ne + e + 1]]`.
    let ne = fine.offsets.len();
    let mut starts = vec![0];
    let mut pairs: Vec<(usize, f64)> = Vec::new();
    for per_child in &table {
        for per_entry in per_child {
            pairs.extend_from_slice(per_entry);
            starts.push(pairs.len());
        }
    }
    // The coarse stencil of the unknown `ci`, whose child `2I` is fine node `f0`,
    // into `acc` (zeroed).
    let stencil_of = |ci: usize, f0: isize, acc: &mut [f64]| {
        for (ki, (_, ooff, _)) in kids.iter().enumerate() {
            let i = (f0 + ooff) as usize;
            if !fine.mask[i] {
                continue;
            }
            for (e, &off) in fine.offsets.iter().enumerate() {
                if !fine.mask[(i as isize + off) as usize] {
                    continue;
                }
                let a = fine.coef(i, e);
                if a == 0.0 {
                    continue;
                }
                let k = ki * ne + e;
                for &(jc, w) in &pairs[starts[k]..starts[k + 1]] {
                    acc[jc] += w * a;
                }
            }
        }
        // Couplings to coarse nodes that are not unknowns are dropped (summed above
        // without a test in the inner loop, which costs less).
        for (a, &o) in acc.iter_mut().zip(&coffsets) {
            if !mask[(ci as isize + o) as usize] {
                *a = 0.0;
            }
        }
    };
    let rl = cl.row_len();
    // Every coarse unknown as (coarse index, fine index of its child 2I), row by row.
    let unknowns_of_row = |q: usize| {
        let fbase = cl.interior_row(q).map(|c| fine_row_base(fl, c));
        let (mask, pad) = (&mask, cl.pad);
        (0..cl.shape[0]).filter_map(move |xi| {
            let ci = q * rl + pad + xi;
            let f0 = (fbase? + 2 * xi) as isize;
            mask[ci].then_some((ci, f0))
        })
    };
    let hood = patterns
        .then(|| Neighbourhood::new(fine, &cl, rf, rc))
        .flatten();
    // A coarse stencil depends only on its pattern, and a map has few patterns, so
    // each is computed once (at its first node in row order, so the result is the
    // same as node by node).
    let by_patterns = |(class, first): (Vec<u32>, Vec<(usize, isize)>)| {
        let mut table = vec![0.0; first.len() * kc];
        table
            .par_chunks_mut(kc)
            .zip(&first)
            .for_each(|(acc, &(ci, f0))| stencil_of(ci, f0, acc));
        CoarseRows::Classes { table, class }
    };
    let rows = match hood {
        Some(h) if !h.classes => by_patterns(classify(&cl, &mask, |q| {
            unknowns_of_row(q).map(|(ci, f0)| (ci, f0, h.unknowns(fine, &mask, ci, f0)))
        })),
        Some(h) if h.fine_rows.len() * h.fine_side == 25 => {
            by_patterns(classify(&cl, &mask, |q| {
                unknowns_of_row(q)
                    .map(|(ci, f0)| (ci, f0, h.class_key::<D, 25>(fine, &mask, ci, f0)))
            }))
        }
        Some(h) => by_patterns(classify(&cl, &mask, |q| {
            unknowns_of_row(q).map(|(ci, f0)| (ci, f0, h.class_key::<D, 49>(fine, &mask, ci, f0)))
        })),
        None => {
            let mut coefs = vec![0.0; cl.len * kc];
            coefs
                .par_chunks_mut(rl * kc)
                .enumerate()
                .for_each(|(q, rowc)| {
                    for (ci, f0) in unknowns_of_row(q) {
                        let x = ci - q * rl;
                        stencil_of(ci, f0, &mut rowc[x * kc..(x + 1) * kc]);
                    }
                });
            CoarseRows::Nodes(coefs)
        }
    };
    stored_level(cl, mask, ccoords, coffsets, &rows)
}

/// Number each coarse unknown's pattern (`keys(q)`: the unknowns of padded row `q`
/// with their child `2I` and pattern) in order of first appearance, row by row:
/// the class of every node (`u32::MAX` away from the unknowns) and the first node
/// `(ci, f0)` of each class.
fn classify<const D: usize, K, I>(
    cl: &Layout<D>,
    mask: &[bool],
    keys: impl Fn(usize) -> I + Sync,
) -> (Vec<u32>, Vec<(usize, isize)>)
where
    K: Copy + Eq + std::hash::Hash + Send,
    I: Iterator<Item = (usize, isize, K)>,
{
    let rl = cl.row_len();
    // Per row, in parallel: its distinct patterns in order of first appearance (with
    // their first node) and each unknown's number among them.
    let mut class = vec![u32::MAX; mask.len()];
    let distinct: Vec<Vec<(K, usize, isize)>> = class
        .par_chunks_mut(rl)
        .enumerate()
        .map(|(q, row)| {
            let mut distinct = Vec::new();
            let mut seen: FxHashMap<K, u32> = FxHashMap::default();
            let mut last: Option<(K, u32)> = None;
            for (ci, f0, key) in keys(q) {
                let k = match last {
                    Some((l, k)) if l == key => k,
                    _ => *seen.entry(key).or_insert_with(|| {
                        distinct.push((key, ci, f0));
                        (distinct.len() - 1) as u32
                    }),
                };
                last = Some((key, k));
                row[ci - q * rl] = k;
            }
            distinct
        })
        .collect();
    // In row order: the global number of each row's patterns.
    let mut global: FxHashMap<K, u32> = FxHashMap::default();
    let mut first = Vec::new();
    let numbers: Vec<Vec<u32>> = distinct
        .iter()
        .map(|row| {
            row.iter()
                .map(|&(key, ci, f0)| {
                    *global.entry(key).or_insert_with(|| {
                        first.push((ci, f0));
                        (first.len() - 1) as u32
                    })
                })
                .collect()
        })
        .collect();
    class
        .par_chunks_mut(rl)
        .zip(&numbers)
        .for_each(|(row, numbers)| {
            for c in row.iter_mut().filter(|c| **c != u32::MAX) {
                *c = numbers[*c as usize];
            }
        });
    (class, first)
}

/// The coarse level with stencils `rows` (of the offsets `ccoords`) on the unknowns
/// `mask`, stored by halves in single precision.
fn stored_level<const D: usize>(
    cl: Layout<D>,
    mask: Vec<bool>,
    ccoords: Vec<[isize; D]>,
    coffsets: Vec<isize>,
    rows: &CoarseRows,
) -> Level<D> {
    let kc = ccoords.len();
    let centre = ccoords
        .iter()
        .position(|o| o.iter().all(|&c| c == 0))
        .expect("centre");
    let dinv: Vec<f64> = (0..cl.len)
        .into_par_iter()
        .map(|i| {
            if mask[i] {
                1.0 / rows.get(i, centre, kc)
            } else {
                0.0
            }
        })
        .collect();
    // Entry-major (applied per entry), the centre and the entries of positive offset
    // only (the operator is symmetric).
    let mut half: Vec<usize> = vec![centre];
    half.extend((0..kc).filter(|&e| coffsets[e] > 0));
    let lookup: Vec<(usize, isize)> = (0..kc)
        .map(|e| {
            let o = coffsets[e];
            let k = half
                .iter()
                .position(|&h| coffsets[h] == o.abs())
                .expect("every offset or its mirror is stored");
            (k, if o < 0 { o } else { 0 })
        })
        .collect();
    let len = cl.len;
    let mut by_entry = vec![0.0f32; len * half.len()];
    by_entry
        .par_chunks_mut(len)
        .zip(&half)
        .for_each(|(out, &e)| match rows {
            CoarseRows::Classes { table, class } => {
                for (v, &c) in out.iter_mut().zip(class) {
                    if c != u32::MAX {
                        *v = table[c as usize * kc + e] as f32;
                    }
                }
            }
            CoarseRows::Nodes(coefs) => {
                for (v, row) in out.iter_mut().zip(coefs.chunks_exact(kc)) {
                    *v = row[e] as f32;
                }
            }
        });
    // Nodes of one class have the same stencil; without classes, each its own.
    let classes = match rows {
        CoarseRows::Classes { class, .. } => class.clone(),
        CoarseRows::Nodes(_) => (0..len)
            .map(|i| if mask[i] { i as u32 } else { u32::MAX })
            .collect(),
    };
    let mut stored = Stored {
        offsets: half.iter().map(|&e| coffsets[e]).collect(),
        coefs: by_entry,
        lookup,
        classes,
        uniform: Vec::new(),
        plain: Vec::new(),
    };
    stored.find_uniform(&mask);
    Level {
        unknowns: mask.par_iter().filter(|&&m| m).count(),
        active: active_rows(&cl, &mask),
        layout: cl,
        mask,
        coords: ccoords,
        offsets: coffsets,
        coefs: Coefs::Stored(stored),
        dinv,
        lmax: 2.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::stencil::Stencil;

    /// Packing flags by the word product gives the bits of a plain loop, for every
    /// width and start (also the last ones, which cannot read a whole word).
    #[test]
    fn packed_flags_are_the_flags() {
        let mask: Vec<bool> = (0u64..300)
            .map(|i| (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 61) % 3 == 0)
            .collect();
        for n in 1..=8 {
            for start in 0..=mask.len() - n {
                let plain = (0..n).fold(0u8, |b, j| b | (u8::from(mask[start + j]) << j));
                assert_eq!(pack(&mask, start, n), plain, "start {start}, width {n}");
            }
        }
    }

    /// Coarse levels made pattern by pattern equal those made node by node, for both
    /// operators, on a mask with round obstacles, a thin wall and a ragged edge.
    /// A 181 × 141 mask with round obstacles, a thin wall and a ragged edge.
    fn ragged_mask() -> (Layout<2>, Vec<bool>) {
        let (w, h) = (181, 141);
        let layout = Layout::new([w, h], 3);
        let mut mask = vec![false; layout.len];
        for y in 0..h {
            for x in 0..w {
                let (fx, fy) = (x as f64, y as f64);
                let obstacle = (fx - 60.0).hypot(fy - 45.0) < 22.5
                    || (fx - 132.0).hypot(fy - 93.0) < 12.6
                    || (fx - 40.0).hypot(fy - 110.0) < 5.3
                    || (x == 99 && y > 15 && y < 120)
                    || (x + 2 * y) % 23 == 0 && x > 150;
                mask[layout.index([x, y])] = !obstacle && x > 1 && y > 1 && x < w - 2;
            }
        }
        (layout, mask)
    }

    /// Pseudo-random values on the unknowns of `mask`, zero elsewhere.
    fn values_on(mask: &[bool]) -> Vec<f64> {
        (0..mask.len())
            .map(|i| {
                let h = (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 40;
                if mask[i] {
                    h as f64 / (1u64 << 24) as f64 - 0.5
                } else {
                    0.0
                }
            })
            .collect()
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The solver's AVX2 path gives the baseline's solve, bit for bit, and blocks of
    /// coarse nodes with the common stencil row, applied with constant coefficients,
    /// give the products of their stored coefficients, bit for bit.
    #[test]
    fn the_fast_paths_give_the_baseline_bits() {
        use crate::solver::simd::BASELINE_ONLY;
        use std::sync::atomic::Ordering;
        let (layout, mask) = ragged_mask();
        for (stencil, smoothing) in [
            (
                Stencil::laplacian(),
                Smoothing {
                    degree: 1,
                    ratio: 4.0,
                    cycles: 1,
                    warm_cycles: 1,
                },
            ),
            (
                Stencil::biharmonic(),
                Smoothing {
                    degree: 2,
                    ratio: 6.0,
                    cycles: 2,
                    warm_cycles: 2,
                },
            ),
        ] {
            let fine = Level::constant(layout.clone(), mask.clone(), &stencil);
            let hierarchy = Hierarchy::build(&fine, smoothing).unwrap().unwrap();
            let b = values_on(&mask);
            let solve = |baseline: bool| {
                BASELINE_ONLY.store(baseline, Ordering::Relaxed);
                let mut x = vec![0.0; layout.len];
                let c = hierarchy.pcg(&fine, &b, &mut x, 1e-10, 100, false);
                BASELINE_ONLY.store(false, Ordering::Relaxed);
                assert!(c.residual <= 1e-10, "{c:?}");
                x
            };
            assert_eq!(bits(&solve(false)), bits(&solve(true)));

            let coarse = &hierarchy.coarse[0];
            let Coefs::Stored(st) = &coarse.coefs else {
                panic!("coarse levels store their coefficients");
            };
            let plain_blocks = st.plain.chunks(16).filter(|b| b.iter().all(|&p| p)).count();
            assert!(plain_blocks > 20, "{plain_blocks} blocks of the common row");
            let mut stored_only = coarse.clone();
            if let Coefs::Stored(st) = &mut stored_only.coefs {
                st.plain.fill(false);
            }
            let x = values_on(&coarse.mask);
            let (mut y1, mut y2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            coarse.apply(&x, None, &mut y1);
            stored_only.apply(&x, None, &mut y2);
            assert_eq!(bits(&y1), bits(&y2));
            assert!(y1.iter().any(|&v| v != 0.0));
        }
    }

    #[test]
    fn stencil_patterns_give_the_node_by_node_coarse_levels() {
        let (layout, mask) = ragged_mask();
        for stencil in [Stencil::laplacian(), Stencil::biharmonic()] {
            let mut a = Level::constant(layout.clone(), mask.clone(), &stencil);
            let mut b = a.clone();
            // Three coarse levels: the first from the constant stencil, the others
            // from stored stencils (patterns that name the fine nodes' classes).
            for depth in 1..=3 {
                (a, b) = (galerkin_by(&a, true), galerkin_by(&b, false));
                let (Coefs::Stored(sa), Coefs::Stored(sb)) = (&a.coefs, &b.coefs) else {
                    panic!("coarse levels store their coefficients");
                };
                assert!(sa.coefs.iter().any(|&c| c != 0.0));
                assert_eq!(sa.coefs, sb.coefs, "level {depth}");
                assert_eq!(a.dinv, b.dinv, "level {depth}");
                assert_eq!(a.mask, b.mask, "level {depth}");
                // The patterns repeat: far fewer classes than unknowns (on the
                // levels large enough to have open space).
                let classes: std::collections::HashSet<u32> = sa
                    .classes
                    .iter()
                    .copied()
                    .filter(|&c| c != u32::MAX)
                    .collect();
                assert!(
                    depth > 2 || classes.len() * 2 < a.unknowns,
                    "level {depth}: {} classes for {} unknowns",
                    classes.len(),
                    a.unknowns
                );
                // Nodes of one class have the same stored stencil.
                let entries = sa.offsets.len();
                let mut row_of = std::collections::HashMap::new();
                for (i, &c) in sa
                    .classes
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| **c != u32::MAX)
                {
                    let row: Vec<u32> = (0..entries)
                        .map(|k| sa.coefs[k * a.layout.len + i].to_bits())
                        .collect();
                    assert_eq!(*row_of.entry(c).or_insert_with(|| row.clone()), row);
                }
            }
        }
    }
}
