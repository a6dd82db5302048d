//! Run-time choice of the instruction set for the hot calls. Every public kinematics, dynamics
//! and redundancy call is compiled twice: for the x86-64 baseline (SSE2) and, on x86-64, with
//! AVX2 enabled (`#[target_feature(enable = "avx2")]`: three-operand VEX instructions and
//! 256-bit registers, fewer instructions for the same arithmetic), and each call takes the AVX2
//! copy when the CPU has it. Both copies compute bit-identical results: Rust never contracts
//! `a * b + c` into a fused multiply-add, nor reorders floating-point operations, whatever
//! the target features (`tests/simd.rs` checks the two paths bit for bit).

use std::sync::atomic::{AtomicBool, Ordering};

static PORTABLE: AtomicBool = AtomicBool::new(false);

/// Force the portable (x86-64 baseline) code path for every later call in this process
/// (`true`), or allow the AVX2 path again (`false`, the default). For measurements and tests.
pub fn force_portable(on: bool) {
    PORTABLE.store(on, Ordering::Relaxed);
}

/// Whether the hot calls take the AVX2 path (the CPU has AVX2 and the portable path is not
/// forced).
#[inline(always)]
pub fn uses_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !PORTABLE.load(Ordering::Relaxed) && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `simd_dispatch!(impl_fn, avx2_fn, args…)`: calls `avx2_fn(args…)` when [`uses_avx2`] says
/// so, else `impl_fn(args…)`. `avx2_fn` must be the `#[target_feature(enable = "avx2")]`
/// wrapper of `impl_fn` (same arguments).
macro_rules! simd_dispatch {
    ($imp:expr, $avx:expr, $($arg:expr),* $(,)?) => {{
        #[cfg(target_arch = "x86_64")]
        {
            if $crate::simd::uses_avx2() {
                // SAFETY: the only precondition of calling a function compiled with
                // `#[target_feature(enable = "avx2")]` is that the CPU supports AVX2, and
                // `uses_avx2()` has just checked that with `is_x86_feature_detected!`.
                return unsafe { $avx($($arg),*) };
            }
        }
        $imp($($arg),*)
    }};
}
pub(crate) use simd_dispatch;
