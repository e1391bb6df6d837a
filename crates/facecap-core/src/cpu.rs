//! Wider vector code where the CPU has it.
//!
//! [`fast`] runs a closure compiled for AVX2 when the processor has it (and as portable
//! x86-64 code otherwise). Only AVX2, not FMA: fused multiply-adds round differently, and
//! facecap's results are meant to be the same on every x86-64 machine; AVX2 alone only
//! widens the same IEEE operations (the hot loops keep their explicit partial sums, so
//! even reductions add in the same order). The closure's loops must inline into it
//! to be compiled wide, and so must the closure itself: mark it `#[inline(always)]`
//! (`fast(#[inline(always)] || work())`, with `work` `#[inline(always)]` too). Without
//! the mark the compiler kept larger closures as functions of their own, compiled for
//! plain x86-64: until 2026-12-22 the pyramid's blur and edge features ran without
//! AVX2 for that reason (perf showed no `ymm` register in them), at half the speed.

/// Runs `f`, compiled for AVX2 when the processor has it.
#[inline(always)]
pub fn fast<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor supports AVX2, checked just above.
            return unsafe { avx2(f) };
        }
    }
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(test)]
mod tests {
    #[test]
    fn runs_the_closure_once_with_the_same_result() {
        let v: Vec<f32> = (0..1000).map(|i| i as f32 * 0.37).collect();
        let mut calls = 0;
        let a = super::fast(|| {
            calls += 1;
            v.iter().map(|x| x.sqrt()).sum::<f32>()
        });
        let b: f32 = v.iter().map(|x| x.sqrt()).sum();
        assert_eq!(calls, 1);
        assert_eq!(a, b);
    }
}
