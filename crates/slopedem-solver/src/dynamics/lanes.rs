//! Four f64 lanes for the contact kernel, in two implementations with the same IEEE
//! operations lane by lane: [`P4`] (plain arrays, any CPU) and [`F4`] (AVX2 registers,
//! selected at run time). Rust never contracts a·b + c into a fused multiply-add, so both
//! give bit-identical results.
//!
//! Every method is `unsafe` only because the AVX2 ones require the CPU feature; [`P4`]'s
//! are safe in substance.

#![allow(clippy::missing_safety_doc)]

/// Portable lanes.
#[derive(Clone, Copy)]
pub(crate) struct P4(pub [f64; 4]);

/// Portable lane mask.
#[derive(Clone, Copy)]
pub(crate) struct M4(pub [bool; 4]);

macro_rules! p4_binop {
    ($name:ident, $op:tt) => {
        #[inline(always)]
        pub(crate) unsafe fn $name(self, o: Self) -> Self {
            P4([self.0[0] $op o.0[0], self.0[1] $op o.0[1], self.0[2] $op o.0[2], self.0[3] $op o.0[3]])
        }
    };
}

impl P4 {
    #[inline(always)]
    pub(crate) unsafe fn splat(x: f64) -> Self {
        P4([x; 4])
    }
    #[inline(always)]
    pub(crate) unsafe fn load(v: &[f64], i: usize) -> Self {
        P4(v[i..i + 4].try_into().expect("lane group in bounds"))
    }
    #[inline(always)]
    pub(crate) unsafe fn store(self, v: &mut [f64], i: usize) {
        v[i..i + 4].copy_from_slice(&self.0)
    }
    #[inline(always)]
    pub(crate) unsafe fn to_array(self) -> [f64; 4] {
        self.0
    }
    /// The lane sums of four vectors, each as (x0 + x1) + (x2 + x3): `[Σa, Σb, Σc, Σd]`.
    #[inline(always)]
    pub(crate) unsafe fn reduce4(a: Self, b: Self, c: Self, d: Self) -> [f64; 4] {
        let s = |x: [f64; 4]| (x[0] + x[1]) + (x[2] + x[3]);
        [s(a.0), s(b.0), s(c.0), s(d.0)]
    }
    p4_binop!(add, +);
    p4_binop!(sub, -);
    p4_binop!(mul, *);
    p4_binop!(div, /);
    #[inline(always)]
    pub(crate) unsafe fn max(self, o: Self) -> Self {
        P4(std::array::from_fn(|q| {
            if self.0[q] > o.0[q] {
                self.0[q]
            } else {
                o.0[q]
            }
        }))
    }
    #[inline(always)]
    pub(crate) unsafe fn sqrt(self) -> Self {
        P4(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    pub(crate) unsafe fn lt(self, o: Self) -> M4 {
        M4(std::array::from_fn(|q| self.0[q] < o.0[q]))
    }
    #[inline(always)]
    pub(crate) unsafe fn gt(self, o: Self) -> M4 {
        M4(std::array::from_fn(|q| self.0[q] > o.0[q]))
    }
    /// `m ? a : b` lane by lane.
    #[inline(always)]
    pub(crate) unsafe fn select(m: M4, a: Self, b: Self) -> Self {
        P4(std::array::from_fn(
            |q| if m.0[q] { a.0[q] } else { b.0[q] },
        ))
    }
}

impl M4 {
    #[inline(always)]
    pub(crate) unsafe fn or(self, o: Self) -> Self {
        M4(std::array::from_fn(|q| self.0[q] || o.0[q]))
    }
    #[inline(always)]
    pub(crate) unsafe fn and(self, o: Self) -> Self {
        M4(std::array::from_fn(|q| self.0[q] && o.0[q]))
    }
    #[inline(always)]
    pub(crate) unsafe fn and_not(self, o: Self) -> Self {
        M4(std::array::from_fn(|q| self.0[q] && !o.0[q]))
    }
    #[inline(always)]
    pub(crate) unsafe fn to_array(self) -> [bool; 4] {
        self.0
    }
    /// Whether any lane is set.
    #[inline(always)]
    pub(crate) unsafe fn any(self) -> bool {
        self.0.iter().any(|&b| b)
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) use avx::{F4, MF4};

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;

    /// AVX2 lanes.
    #[derive(Clone, Copy)]
    pub(crate) struct F4(pub __m256d);

    /// AVX2 lane mask (all-ones or all-zeros per lane).
    #[derive(Clone, Copy)]
    pub(crate) struct MF4(pub __m256d);

    macro_rules! f4_binop {
        ($name:ident, $intr:ident) => {
            #[inline]
            #[target_feature(enable = "avx2")]
            pub(crate) unsafe fn $name(self, o: Self) -> Self {
                F4($intr(self.0, o.0))
            }
        };
    }

    impl F4 {
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn splat(x: f64) -> Self {
            F4(_mm256_set1_pd(x))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn load(v: &[f64], i: usize) -> Self {
            assert!(i + 4 <= v.len(), "lane group in bounds");
            // SAFETY: in bounds (checked); unaligned load.
            F4(unsafe { _mm256_loadu_pd(v.as_ptr().add(i)) })
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn store(self, v: &mut [f64], i: usize) {
            assert!(i + 4 <= v.len(), "lane group in bounds");
            // SAFETY: in bounds (checked); unaligned store.
            unsafe { _mm256_storeu_pd(v.as_mut_ptr().add(i), self.0) }
        }
        /// The lane sums of four vectors, each as (x0 + x1) + (x2 + x3), like [`super::P4`]'s.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn reduce4(a: Self, b: Self, c: Self, d: Self) -> [f64; 4] {
            // [a0+a1, b0+b1, a2+a3, b2+b3] and [c0+c1, d0+d1, c2+c3, d2+d3].
            let t0 = _mm256_hadd_pd(a.0, b.0);
            let t1 = _mm256_hadd_pd(c.0, d.0);
            let lo = _mm256_permute2f128_pd::<0x20>(t0, t1);
            let hi = _mm256_permute2f128_pd::<0x31>(t0, t1);
            // SAFETY: this function runs only where AVX2 is enabled, as `to_array` needs.
            unsafe { F4(_mm256_add_pd(lo, hi)).to_array() }
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            // SAFETY: a has room for four f64.
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        f4_binop!(add, _mm256_add_pd);
        f4_binop!(sub, _mm256_sub_pd);
        f4_binop!(mul, _mm256_mul_pd);
        f4_binop!(div, _mm256_div_pd);
        /// Lane-wise `self > o ? self : o` (as the portable version; NaN-free inputs).
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn max(self, o: Self) -> Self {
            let m = _mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0);
            F4(_mm256_blendv_pd(o.0, self.0, m))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn sqrt(self) -> Self {
            F4(_mm256_sqrt_pd(self.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn lt(self, o: Self) -> MF4 {
            MF4(_mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn gt(self, o: Self) -> MF4 {
            MF4(_mm256_cmp_pd::<_CMP_GT_OQ>(self.0, o.0))
        }
        /// `m ? a : b` lane by lane.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn select(m: MF4, a: Self, b: Self) -> Self {
            F4(_mm256_blendv_pd(b.0, a.0, m.0))
        }
    }

    impl MF4 {
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn or(self, o: Self) -> Self {
            MF4(_mm256_or_pd(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn and(self, o: Self) -> Self {
            MF4(_mm256_and_pd(self.0, o.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn and_not(self, o: Self) -> Self {
            MF4(_mm256_andnot_pd(o.0, self.0))
        }
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn to_array(self) -> [bool; 4] {
            let bits = _mm256_movemask_pd(self.0);
            [bits & 1 != 0, bits & 2 != 0, bits & 4 != 0, bits & 8 != 0]
        }
        /// Whether any lane is set.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn any(self) -> bool {
            _mm256_movemask_pd(self.0) != 0
        }
    }
}
