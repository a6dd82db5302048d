//! Groups of f64 lanes for the DLS system (`linalg::Spd6System`), with one implementation per
//! instruction set: [`Avx2`] (4 lanes in one 256-bit register), and the portable [`Portable`]
//! (the x86-64 baseline SSE2: 4 lanes as two 128-bit registers; plain arrays off x86-64).
//! The compiler's automatic vectorisation of the same loops on arrays gives scalar code (it
//! splits the loop-carried accumulators into scalars); these types keep the arithmetic in
//! vector registers.
//!
//! Every operation is one IEEE-754 multiply, add or subtract per lane (no fused multiply-add,
//! no reordering), so all implementations compute bit-identical results (`tests/it/simd.rs`).

/// 4-lane (`V4`) and 2-lane (`V2`) groups of f64 and their lane-wise arithmetic.
pub(crate) trait Lanes: Copy {
    type V4: Copy;
    type V2: Copy;
    fn v4(self, a: [f64; 4]) -> Self::V4;
    fn a4(self, v: Self::V4) -> [f64; 4];
    fn splat4(self, x: f64) -> Self::V4;
    fn add4(self, a: Self::V4, b: Self::V4) -> Self::V4;
    fn sub4(self, a: Self::V4, b: Self::V4) -> Self::V4;
    fn mul4(self, a: Self::V4, b: Self::V4) -> Self::V4;
    fn v2(self, a: [f64; 2]) -> Self::V2;
    fn a2(self, v: Self::V2) -> [f64; 2];
    fn splat2(self, x: f64) -> Self::V2;
    fn add2(self, a: Self::V2, b: Self::V2) -> Self::V2;
    fn sub2(self, a: Self::V2, b: Self::V2) -> Self::V2;
    fn mul2(self, a: Self::V2, b: Self::V2) -> Self::V2;
    /// Whether [`Lanes::sin_cos4`] evaluates the four angles at once (otherwise callers with
    /// fewer angles, or some lanes unused, call `sincos::sin_cos` per angle).
    const WIDE_SIN_COS: bool = false;
    /// `sincos::sin_cos` of four angles, as (sines, cosines). Lane by lane here; the AVX2
    /// lanes evaluate the same operations on four lanes at once (the same bits).
    #[inline(always)]
    fn sin_cos4(self, x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
        let mut s = [0.0; 4];
        let mut c = [0.0; 4];
        for i in 0..4 {
            (s[i], c[i]) = crate::sincos::sin_cos(x[i]);
        }
        (s, c)
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{Avx2, Sse2 as Portable};

#[cfg(not(target_arch = "x86_64"))]
pub(crate) use scalar::Scalar as Portable;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Lanes;
    use std::arch::x86_64::*;

    // SSE2 is part of the x86-64 baseline: every x86-64 CPU has it, and the standard x86-64
    // targets compile with it enabled. The `unsafe` blocks of `sse` below rely on that alone
    // (the intrinsics have no other precondition; loads and stores go through references to
    // arrays of the right length).
    #[cfg(not(target_feature = "sse2"))]
    compile_error!("railmill-robot expects an x86-64 target with SSE2 (the x86-64 baseline)");

    mod sse {
        use std::arch::x86_64::*;
        #[inline(always)]
        pub(super) fn load(a: &[f64; 2]) -> __m128d {
            // SAFETY: SSE2 is in the x86-64 baseline (see above); `a` holds 2 f64.
            unsafe { _mm_loadu_pd(a.as_ptr()) }
        }
        #[inline(always)]
        pub(super) fn store(v: __m128d) -> [f64; 2] {
            let mut a = [0.0; 2];
            // SAFETY: SSE2 is in the x86-64 baseline; `a` has room for 2 f64.
            unsafe { _mm_storeu_pd(a.as_mut_ptr(), v) };
            a
        }
        #[inline(always)]
        pub(super) fn splat(x: f64) -> __m128d {
            // SAFETY: SSE2 is in the x86-64 baseline.
            unsafe { _mm_set1_pd(x) }
        }
        #[inline(always)]
        pub(super) fn add(a: __m128d, b: __m128d) -> __m128d {
            // SAFETY: SSE2 is in the x86-64 baseline.
            unsafe { _mm_add_pd(a, b) }
        }
        #[inline(always)]
        pub(super) fn sub(a: __m128d, b: __m128d) -> __m128d {
            // SAFETY: SSE2 is in the x86-64 baseline.
            unsafe { _mm_sub_pd(a, b) }
        }
        #[inline(always)]
        pub(super) fn mul(a: __m128d, b: __m128d) -> __m128d {
            // SAFETY: SSE2 is in the x86-64 baseline.
            unsafe { _mm_mul_pd(a, b) }
        }
    }

    /// The 2-lane group's methods of a [`Lanes`] impl with `V2 = __m128d` (SSE2 for both).
    macro_rules! sse_v2 {
        () => {
            #[inline(always)]
            fn v2(self, a: [f64; 2]) -> __m128d {
                sse::load(&a)
            }
            #[inline(always)]
            fn a2(self, v: __m128d) -> [f64; 2] {
                sse::store(v)
            }
            #[inline(always)]
            fn splat2(self, x: f64) -> __m128d {
                sse::splat(x)
            }
            #[inline(always)]
            fn add2(self, a: __m128d, b: __m128d) -> __m128d {
                sse::add(a, b)
            }
            #[inline(always)]
            fn sub2(self, a: __m128d, b: __m128d) -> __m128d {
                sse::sub(a, b)
            }
            #[inline(always)]
            fn mul2(self, a: __m128d, b: __m128d) -> __m128d {
                sse::mul(a, b)
            }
        };
    }

    /// The x86-64 baseline: 4 lanes as two SSE2 registers.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Sse2;

    impl Sse2 {
        #[inline(always)]
        pub(crate) fn new() -> Self {
            Self
        }
    }

    impl Lanes for Sse2 {
        type V4 = [__m128d; 2];
        type V2 = __m128d;
        #[inline(always)]
        fn v4(self, a: [f64; 4]) -> Self::V4 {
            [sse::load(&[a[0], a[1]]), sse::load(&[a[2], a[3]])]
        }
        #[inline(always)]
        fn a4(self, v: Self::V4) -> [f64; 4] {
            let (l, h) = (sse::store(v[0]), sse::store(v[1]));
            [l[0], l[1], h[0], h[1]]
        }
        #[inline(always)]
        fn splat4(self, x: f64) -> Self::V4 {
            [sse::splat(x); 2]
        }
        #[inline(always)]
        fn add4(self, a: Self::V4, b: Self::V4) -> Self::V4 {
            [sse::add(a[0], b[0]), sse::add(a[1], b[1])]
        }
        #[inline(always)]
        fn sub4(self, a: Self::V4, b: Self::V4) -> Self::V4 {
            [sse::sub(a[0], b[0]), sse::sub(a[1], b[1])]
        }
        #[inline(always)]
        fn mul4(self, a: Self::V4, b: Self::V4) -> Self::V4 {
            [sse::mul(a[0], b[0]), sse::mul(a[1], b[1])]
        }
        sse_v2!();
    }

    /// AVX2: 4 lanes in one 256-bit register (2-lane groups as with SSE2, VEX-encoded where
    /// AVX is enabled). A value of this type is a proof that the CPU supports AVX2: it is only
    /// made by [`Avx2::new_unchecked`], whose contract is exactly that.
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Avx2(());

    impl Avx2 {
        /// # Safety
        /// The CPU executing the program must support AVX2 (check with
        /// `is_x86_feature_detected!("avx2")`, e.g. through `simd::uses_avx2`).
        #[inline(always)]
        pub(crate) unsafe fn new_unchecked() -> Self {
            Self(())
        }
    }

    // Every `unsafe` block below calls an AVX intrinsic; its only precondition is that the
    // CPU supports AVX (implied by AVX2), which the `Avx2` value passed as `self` proves (see
    // the type). Loads and stores go through references to arrays of 4 f64.
    impl Lanes for Avx2 {
        type V4 = __m256d;
        type V2 = __m128d;
        #[inline(always)]
        fn v4(self, a: [f64; 4]) -> __m256d {
            // SAFETY: see the comment on this impl.
            unsafe { _mm256_loadu_pd(a.as_ptr()) }
        }
        #[inline(always)]
        fn a4(self, v: __m256d) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: see the comment on this impl.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), v) };
            a
        }
        #[inline(always)]
        fn splat4(self, x: f64) -> __m256d {
            // SAFETY: see the comment on this impl.
            unsafe { _mm256_set1_pd(x) }
        }
        #[inline(always)]
        fn add4(self, a: __m256d, b: __m256d) -> __m256d {
            // SAFETY: see the comment on this impl.
            unsafe { _mm256_add_pd(a, b) }
        }
        #[inline(always)]
        fn sub4(self, a: __m256d, b: __m256d) -> __m256d {
            // SAFETY: see the comment on this impl.
            unsafe { _mm256_sub_pd(a, b) }
        }
        #[inline(always)]
        fn mul4(self, a: __m256d, b: __m256d) -> __m256d {
            // SAFETY: see the comment on this impl.
            unsafe { _mm256_mul_pd(a, b) }
        }
        sse_v2!();

        const WIDE_SIN_COS: bool = true;

        #[inline(always)]
        fn sin_cos4(self, x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
            use crate::sincos::{in_kernel_range, kernel, sin_cos};
            if !x.iter().all(|&x| in_kernel_range(x)) {
                let mut s = [0.0; 4];
                let mut c = [0.0; 4];
                for i in 0..4 {
                    (s[i], c[i]) = sin_cos(x[i]);
                }
                return (s, c);
            }
            let v = Y(self, self.v4(x));
            let (t, s, c) = kernel(v);
            // SAFETY (each block): AVX2 intrinsics; `self` proves the CPU has AVX2 (see the
            // impl comment above).
            // The quadrant as in `sin_cos`: swap on odd k (the sign bit of t's bits shifted
            // left by 63 selects in `blendv`), sign flips from bit 1 of k and of k + 1.
            let ki = unsafe { _mm256_castpd_si256(t.1) };
            let odd = unsafe { _mm256_castsi256_pd(_mm256_slli_epi64::<63>(ki)) };
            let (a, b) = unsafe {
                (
                    _mm256_blendv_pd(s.1, c.1, odd),
                    _mm256_blendv_pd(c.1, s.1, odd),
                )
            };
            let sign = unsafe { _mm256_set1_epi64x(i64::MIN) };
            let fs = unsafe { _mm256_and_si256(_mm256_slli_epi64::<62>(ki), sign) };
            let one = unsafe { _mm256_set1_epi64x(1) };
            let fc = unsafe {
                _mm256_and_si256(_mm256_slli_epi64::<62>(_mm256_add_epi64(ki, one)), sign)
            };
            let sin = unsafe { _mm256_xor_pd(a, _mm256_castsi256_pd(fs)) };
            let cos = unsafe { _mm256_xor_pd(b, _mm256_castsi256_pd(fc)) };
            (self.a4(sin), self.a4(cos))
        }
    }

    /// Four f64 in a 256-bit register, for `sincos::kernel`; made only in `Avx2::sin_cos4`
    /// (with the `Avx2` proof it carries, which the operations' `unsafe` blocks rely on).
    #[derive(Clone, Copy)]
    struct Y(Avx2, __m256d);

    impl std::ops::Add for Y {
        type Output = Y;
        #[inline(always)]
        fn add(self, b: Y) -> Y {
            Y(self.0, self.0.add4(self.1, b.1))
        }
    }
    impl std::ops::Sub for Y {
        type Output = Y;
        #[inline(always)]
        fn sub(self, b: Y) -> Y {
            Y(self.0, self.0.sub4(self.1, b.1))
        }
    }
    impl std::ops::Mul for Y {
        type Output = Y;
        #[inline(always)]
        fn mul(self, b: Y) -> Y {
            Y(self.0, self.0.mul4(self.1, b.1))
        }
    }
    impl crate::sincos::Real for Y {
        #[inline(always)]
        fn c(self, x: f64) -> Y {
            Y(self.0, self.0.splat4(x))
        }
    }
}

// Compiled for the unit tests on x86-64 too, which check it against the SSE2 and AVX2 lanes.
#[cfg(any(test, not(target_arch = "x86_64")))]
pub(crate) mod scalar {
    use super::Lanes;

    /// Plain arrays (targets other than x86-64).
    #[derive(Clone, Copy, Debug)]
    pub(crate) struct Scalar;

    impl Scalar {
        #[inline(always)]
        #[allow(dead_code)] // used as `Portable::new` off x86-64 only
        pub(crate) fn new() -> Self {
            Self
        }
    }

    #[inline(always)]
    fn zip<const L: usize>(a: [f64; L], b: [f64; L], f: impl Fn(f64, f64) -> f64) -> [f64; L] {
        let mut r = a;
        for i in 0..L {
            r[i] = f(a[i], b[i]);
        }
        r
    }

    impl Lanes for Scalar {
        type V4 = [f64; 4];
        type V2 = [f64; 2];
        fn v4(self, a: [f64; 4]) -> [f64; 4] {
            a
        }
        fn a4(self, v: [f64; 4]) -> [f64; 4] {
            v
        }
        fn splat4(self, x: f64) -> [f64; 4] {
            [x; 4]
        }
        fn add4(self, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
            zip(a, b, |x, y| x + y)
        }
        fn sub4(self, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
            zip(a, b, |x, y| x - y)
        }
        fn mul4(self, a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
            zip(a, b, |x, y| x * y)
        }
        fn v2(self, a: [f64; 2]) -> [f64; 2] {
            a
        }
        fn a2(self, v: [f64; 2]) -> [f64; 2] {
            v
        }
        fn splat2(self, x: f64) -> [f64; 2] {
            [x; 2]
        }
        fn add2(self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
            zip(a, b, |x, y| x + y)
        }
        fn sub2(self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
            zip(a, b, |x, y| x - y)
        }
        fn mul2(self, a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
            zip(a, b, |x, y| x * y)
        }
    }
}
