//! Running lane-batched code with the vector instructions the CPU has.
//!
//! The hot loops are written as scalar code over `for l in 0..LANES` that LLVM vectorises
//! (stable Rust, no intrinsics). A generic x86-64 build may only use SSE2, two lanes wide and
//! without fused multiply–adds, so the code is compiled into copies for instruction-set
//! extensions as well: AVX-512 (cargo feature `avx512`, on by default) and AVX2 + FMA (unless
//! the build has both already). [`dispatch`] runs a [`Kernel`] from the fastest copy the CPU
//! supports, chosen once per process; [`run`] does the same for a closure. The kernel's `run`
//! or the closure must be `#[inline(always)]`, and so must the lane loops it calls: only code
//! inlined into a copy is compiled with its features.
//!
//! The copies compute the same bits unless the code asks for fused multiply–adds (through
//! [`Kernel::run`]'s `FMA`): Rust never contracts a multiply and an add into one on its own.

use std::sync::OnceLock;

/// Values a lane loop works on at once: configurations in the batched singular-value kernel,
/// samples in the fills.
pub const LANES: usize = 8;

/// One value per lane.
pub type Lanes = [f64; LANES];

/// Code compiled into every copy, told the copy's properties as constants: `FMA`, the copy has
/// fused multiply–adds (elsewhere `f64::mul_add` is a library call); `SPLIT`, its vectors hold
/// [`LANES`] / 2 values (or fewer), so working on lanes l and l + LANES / 2 in one loop
/// iteration makes two independent instruction streams, which hides the latency of dependency
/// chains (with vectors of [`LANES`] values it would halve the vector width instead).
pub(crate) trait Kernel {
    type Output;

    /// Must be `#[inline(always)]` (see the module docs).
    fn run<const FMA: bool, const SPLIT: bool>(self) -> Self::Output;
}

/// A compiled copy of the lane-batched code that this CPU can run: only the checks of
/// [`Isa::best`] (and of the tests) make one.
#[derive(Clone, Copy)]
pub(crate) struct Isa(Target);

/// The copies for instruction-set extensions: each one's features are both what its function
/// is compiled for and what the CPU is checked for. Fastest first.
macro_rules! isa_copies {
    ($($(#[$cfg:meta])* $copy:ident: $name:ident, [$($feature:tt),+], split = $split:literal;)+) => {
        #[derive(Clone, Copy)]
        enum Target {
            $($(#[$cfg])* $copy,)+
            Portable,
        }

        impl Target {
            /// The copies compiled in, fastest first.
            const ALL: &[Target] = &[$($(#[$cfg])* Target::$copy,)+ Target::Portable];

            fn supported(self) -> bool {
                match self {
                    $($(#[$cfg])* Target::$copy => $(std::is_x86_feature_detected!($feature))&&+,)+
                    Target::Portable => true,
                }
            }

            #[cfg(test)]
            fn name(self) -> &'static str {
                match self {
                    $($(#[$cfg])* Target::$copy => stringify!($name),)+
                    Target::Portable => "portable",
                }
            }
        }

        impl Isa {
            /// Runs `kernel` from this copy.
            #[inline(always)]
            pub(crate) fn run<K: Kernel>(self, kernel: K) -> K::Output {
                match self.0 {
                    $($(#[$cfg])* Target::$copy => {
                        // SAFETY: an `Isa` is only made for a copy the CPU supports.
                        unsafe { $name(kernel) }
                    })+
                    Target::Portable => portable(kernel),
                }
            }
        }

        $(
            /// [`Kernel::run`] compiled for these features. Safety: the CPU must have them.
            $(#[$cfg])*
            $(#[target_feature(enable = $feature)])+
            #[inline(never)]
            unsafe fn $name<K: Kernel>(kernel: K) -> K::Output {
                kernel.run::<true, $split>()
            }
        )+
    };
}

isa_copies! {
    // AVX-512 target features need Rust ≥ 1.89, hence the opt-in feature. Under a generic
    // `target-cpu` LLVM then uses 512-bit vectors (with `-C target-cpu=native` it prefers
    // 256-bit ones on this CPU and the AVX2 copy is as good).
    #[cfg(all(target_arch = "x86_64", feature = "avx512"))]
    Avx512: avx512, ["avx512f", "avx512dq", "avx512vl", "avx2", "fma"], split = false;
    #[cfg(all(target_arch = "x86_64", not(all(target_feature = "avx2", target_feature = "fma"))))]
    Avx2Fma: avx2_fma, ["avx2", "fma"], split = true;
}

/// [`Kernel::run`] compiled for the build's target features. Not inlined, as the other copies
/// cannot be: a kernel called from inside a copy would otherwise carry this one along.
#[inline(never)]
fn portable<K: Kernel>(kernel: K) -> K::Output {
    kernel.run::<{ cfg!(target_feature = "fma") }, true>()
}

impl Isa {
    /// The fastest copy this CPU runs (detected on the first call).
    #[inline(always)]
    pub(crate) fn best() -> Isa {
        static BEST: OnceLock<Isa> = OnceLock::new();
        *BEST.get_or_init(|| Isa(Target::ALL.iter().copied().find(|c| c.supported()).unwrap_or(Target::Portable)))
    }

    /// Every copy this CPU runs, fastest first.
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Isa> {
        Target::ALL.iter().copied().filter(|c| c.supported()).map(Isa).collect()
    }

    #[cfg(test)]
    pub(crate) fn name(self) -> &'static str {
        self.0.name()
    }
}

/// Runs `kernel` from the fastest copy the CPU supports.
#[inline(always)]
pub(crate) fn dispatch<K: Kernel>(kernel: K) -> K::Output {
    Isa::best().run(kernel)
}

/// A closure as a [`Kernel`] that ignores the copy's properties.
struct Call<F>(F);

impl<R, F: FnOnce() -> R> Kernel for Call<F> {
    type Output = R;

    #[inline(always)]
    fn run<const FMA: bool, const SPLIT: bool>(self) -> R {
        (self.0)()
    }
}

/// Calls `f` from the fastest copy the CPU supports.
#[inline(always)]
pub(crate) fn run<R>(f: impl FnOnce() -> R) -> R {
    dispatch(Call(f))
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
