//! Running lane-batched code with the vector instructions the CPU has.
//!
//! The hot loops are written as scalar code over `for l in 0..LANES` that LLVM vectorises
//! (stable Rust, no intrinsics). A generic x86-64 build may only use SSE2, two lanes wide and
//! without fused multiply–adds, so [`run`] calls its closure from a copy compiled for AVX-512
//! (cargo feature `avx512`, on by default) or AVX2 + FMA when the CPU has them. The closure
//! must be `#[inline(always)]`, and so must the lane loops it calls: only code inlined into
//! the copy is compiled with its features.
//!
//! The copies compute the same bits: Rust never contracts a multiply and an add into a fused
//! multiply–add on its own (code that wants one asks for it, as the singular-value kernel does).

/// Calls `f` from the fastest copy the CPU supports.
#[inline(always)]
pub(crate) fn run<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(all(target_arch = "x86_64", feature = "avx512"))]
    {
        if std::is_x86_feature_detected!("avx512f")
            && std::is_x86_feature_detected!("avx512dq")
            && std::is_x86_feature_detected!("avx512vl")
            && std::is_x86_feature_detected!("avx2")
            && std::is_x86_feature_detected!("fma")
        {
            // SAFETY: the CPU has the features `avx512` is compiled for.
            return unsafe { avx512(f) };
        }
    }
    #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: as above.
            return unsafe { avx2_fma(f) };
        }
    }
    f()
}

/// Safety: the CPU must have AVX-512 F, DQ and VL, AVX2 and FMA.
#[cfg(all(target_arch = "x86_64", feature = "avx512"))]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// Safety: the CPU must have AVX2 and FMA.
#[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
#[target_feature(enable = "avx2,fma")]
unsafe fn avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// `a` where `cond` holds, else `b`, through a bit mask. In a lane loop this stays a vector
/// blend: where an arm of an `if` holds a division or a square root, LLVM may keep the `if`
/// a branch and leave the whole loop scalar (it did in the indices kernel's outputs, 7–9 % of
/// the kernel, in `chunk_indices`' k = σ_max/σ_min and in the azimuth of axisymmetric arms).
#[inline(always)]
pub(crate) fn select(cond: bool, a: f64, b: f64) -> f64 {
    let mask = 0u64.wrapping_sub(u64::from(cond));
    f64::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

#[cfg(test)]
mod tests {
    use super::select;

    /// Bit for bit the chosen value, special values included (a mask must not turn −0 into 0,
    /// or a NaN payload into another).
    #[test]
    fn select_returns_the_chosen_bits() {
        let values = [0.0, -0.0, 1.5, -2.0e-310, f64::INFINITY, f64::NEG_INFINITY, f64::NAN, f64::from_bits(0x7ff8_0000_dead_beef)];
        for &a in &values {
            for &b in &values {
                assert_eq!(select(true, a, b).to_bits(), a.to_bits());
                assert_eq!(select(false, a, b).to_bits(), b.to_bits());
            }
        }
    }
}
