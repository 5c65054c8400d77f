//! Wider vectors where the CPU has them: the solver's passes compiled with AVX2 (four
//! doubles per instruction instead of the baseline's two), chosen at run time.
//!
//! AVX2 without FMA rounds every product and sum as the baseline does, so both give
//! the same values, bit for bit, on any x86-64 CPU (and the same as on others).
#![allow(unsafe_code)]

/// `simd!(|| body)`: call the closure compiled for AVX2 when the CPU has it (see
/// [`dispatch`]), marked to be inlined, which is what makes its loops AVX2 code.
macro_rules! simd {
    ($f:expr) => {
        $crate::solver::simd::dispatch(
            #[inline(always)]
            $f,
        )
    };
}
pub(crate) use simd;

/// Run `f` compiled for AVX2 when the CPU has it: `f` is inlined into a function
/// with AVX2 enabled (when it is marked `#[inline(always)]`, as [`simd!`] does), so
/// its loops are vectorised for AVX2; everything it computes is the same either way.
#[inline(always)]
pub(crate) fn dispatch<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && !baseline_only() {
        // SAFETY: the CPU has AVX2 (checked just above), which is all that
        // `with_avx2` requires.
        return unsafe { with_avx2(f) };
    }
    f()
}

/// Tests can turn the wide path off to compare it with the baseline.
#[cfg(test)]
pub(crate) static BASELINE_ONLY: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

#[inline(always)]
fn baseline_only() -> bool {
    #[cfg(test)]
    {
        BASELINE_ONLY.load(std::sync::atomic::Ordering::Relaxed)
    }
    #[cfg(not(test))]
    {
        false
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_result_is_the_baseline_result() {
        let x: Vec<f64> = (0..1000).map(|i| (i as f64).sin() * 1e3).collect();
        let plain: Vec<f64> = x.iter().map(|v| v * 0.3 + v * v / 7.0).collect();
        let wide: Vec<f64> = simd!(|| x.iter().map(|v| v * 0.3 + v * v / 7.0).collect());
        assert_eq!(
            plain.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            wide.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}
