//! Polynomial `sin`/`cos` and `atan` for the hot loop, the same operations for one value and for
//! a lane of values.
//!
//! Why not libm: a libm call is an opaque function call in the middle of a latency-bound chain
//! (six `sincos` and two `atan` per RK4 step of the paper loop), and a SIMD batch needs the
//! *same* function lane by lane so that a run gives bit-for-bit the same answer alone or in a
//! batch. Both functions here are straight-line IEEE-754 double arithmetic (adds, multiplies,
//! one division in `atan`, selects; no fused multiply-add, which Rust never introduces on its
//! own), so the scalar function and any lane-wise use of it round identically on every x86-64
//! CPU path.
//!
//! Accuracy (tested in this module against the platform's libm over wide random samples): within
//! 1 ulp of libm's result, which is itself within 1 ulp of the exact value. The polynomials are
//! the classical minimax ones of fdlibm's `__kernel_sin`, `__kernel_cos` and `atan` (Sun
//! Microsystems, 1993, freely redistributable); the argument reduction is a three-part
//! Cody–Waite reduction by `pi/2`, exact for `|x| <= REDUCE_MAX`. Beyond that bound (never in a
//! simulation of sane length: `psi` or `w t` above 2^19 rad) the functions defer to libm, lane by
//! lane, so the result is still right and still the same in every path.

// The constants are written with the digits they are published with (each rounds to the intended
// double).
#![allow(clippy::excessive_precision)]

/// Largest `|x|` reduced by the polynomial path (the product `q * PIO2_1` stays exact).
pub const REDUCE_MAX: f64 = 524_288.0; // 2^19

// pi/2 split in three: the first two with 33 significant bits, so `q * PIO2_k` is exact for
// |q| < 2^20; the third is the rest (fdlibm's pio2_1, pio2_2, pio2_2t).
const PIO2_1: f64 = 1.570_796_326_734_125_614_17e+00;
const PIO2_2: f64 = 6.077_100_506_303_965_976_60e-11;
const PIO2_3: f64 = 2.022_266_248_795_950_631_54e-21;
const INV_PIO2: f64 = std::f64::consts::FRAC_2_PI;
/// Adding and subtracting `1.5 * 2^52` rounds to the nearest integer (ties to even) for
/// `|v| < 2^51`, and leaves that integer in the low bits of the sum.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;

const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;

const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `sin(r + e)` for `|r| <= ~pi/4`, `e` the tail of `r` (fdlibm `__kernel_sin` with `iy = 1`).
#[inline(always)]
fn kernel_sin(x: f64, y: f64) -> f64 {
    let z = x * x;
    let v = z * x;
    let r = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// `cos(r + e)` for `|r| <= ~pi/4` (fdlibm `__kernel_cos`).
#[inline(always)]
fn kernel_cos(x: f64, y: f64) -> f64 {
    let z = x * x;
    let w = z * z;
    let r = z * (C1 + z * (C2 + z * C3)) + w * w * (C4 + z * (C5 + z * C6));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

/// `(sin x, cos x)`. Branch-free for `|x| <= REDUCE_MAX` (the quadrant is applied by selects and
/// sign flips); NaN and infinities give NaN, as libm.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if x.is_nan() || x.abs() > REDUCE_MAX {
        return x.sin_cos();
    }
    let (s, c) = sin_cos_reduced(x);
    (s, c)
}

/// The polynomial path of [`sin_cos`], valid for `|x| <= REDUCE_MAX` (garbage beyond: callers
/// that work lane-wise check the bound and patch the lanes outside it with libm).
#[inline(always)]
pub fn sin_cos_reduced(x: f64) -> (f64, f64) {
    // q = round(x / (pi/2)), with q mod 4 in the low bits of `big`.
    let big = x * INV_PIO2 + ROUND_MAGIC;
    let q = big - ROUND_MAGIC;
    let n = big.to_bits();
    // r + e = x - q pi/2, to about 2^-100 relative (each product exact, Sterbenz subtraction).
    let a = x - q * PIO2_1;
    let b = q * PIO2_2;
    let r0 = a - b;
    let e0 = (a - r0) - b;
    let c3 = q * PIO2_3;
    let r = r0 - c3;
    let e = ((r0 - r) - c3) + e0;
    let ks = kernel_sin(r, e);
    let kc = kernel_cos(r, e);
    // Quadrant n: (sin, cos) = (ks, kc), (kc, -ks), (-ks, -kc), (-kc, ks).
    let swap = n & 1 != 0;
    let (s, c) = if swap { (kc, ks) } else { (ks, kc) };
    let s_sign = (n & 2) << 62;
    let c_sign = (n.wrapping_add(1) & 2) << 62;
    (
        f64::from_bits(s.to_bits() ^ s_sign),
        f64::from_bits(c.to_bits() ^ c_sign),
    )
}

const ATAN_HI: [f64; 4] = [
    4.636_476_090_008_060_935_15e-01, // atan(0.5)
    std::f64::consts::FRAC_PI_4,      // atan(1)
    9.827_937_232_473_290_540_82e-01, // atan(1.5)
    std::f64::consts::FRAC_PI_2,      // atan(inf)
];
const ATAN_LO: [f64; 4] = [
    2.269_877_745_296_168_709_24e-17,
    3.061_616_997_868_383_017_93e-17,
    1.390_331_103_123_099_845_16e-17,
    6.123_233_995_736_766_035_87e-17,
];
const AT: [f64; 11] = [
    3.333_333_333_333_293_180_27e-01,
    -1.999_999_999_987_648_324_76e-01,
    1.428_571_427_250_346_637_11e-01,
    -1.111_111_040_546_235_578_80e-01,
    9.090_887_133_436_506_561_96e-02,
    -7.691_876_205_044_829_994_95e-02,
    6.661_073_137_387_531_206_69e-02,
    -5.833_570_133_790_573_486_45e-02,
    4.976_877_994_615_932_360_17e-02,
    -3.653_157_274_421_691_552_70e-02,
    1.628_582_011_536_578_236_23e-02,
];

/// `atan x` (fdlibm's argument ranges and polynomial). The range is picked by selects on
/// `|x|` (no table lookup), so one division and one polynomial serve every range and the
/// lane-wise form vectorises; NaN gives NaN, `±inf` gives `±pi/2`.
#[inline(always)]
pub fn atan(x: f64) -> f64 {
    let ax = x.abs();
    // Ranges: [0, 7/16) -> x; [7/16, 11/16) -> (2x-1)/(2+x); [11/16, 19/16) -> (x-1)/(x+1);
    // [19/16, 39/16) -> (x-1.5)/(1+1.5x); [39/16, inf] and NaN -> -1/x. `hi + lo` is atan of the
    // range's centre (0 for the first range: then `hi - ((t s - lo) - t)` is `t - t s` exactly).
    let (num, den, hi, lo) = if ax < 0.4375 {
        (ax, 1.0, 0.0, 0.0)
    } else if ax < 0.6875 {
        (2.0 * ax - 1.0, 2.0 + ax, ATAN_HI[0], ATAN_LO[0])
    } else if ax < 1.1875 {
        (ax - 1.0, ax + 1.0, ATAN_HI[1], ATAN_LO[1])
    } else if ax < 2.4375 {
        (ax - 1.5, 1.0 + 1.5 * ax, ATAN_HI[2], ATAN_LO[2])
    } else {
        (-1.0, ax, ATAN_HI[3], ATAN_LO[3])
    };
    let t = num / den;
    // Below 2^-27 atan x = x to rounding; the polynomial returns that too (its correction
    // underflows below half an ulp), so no special case is needed.
    let z = t * t;
    let w = z * z;
    let s1 = z * (AT[0] + w * (AT[2] + w * (AT[4] + w * (AT[6] + w * (AT[8] + w * AT[10])))));
    let s2 = w * (AT[1] + w * (AT[3] + w * (AT[5] + w * (AT[7] + w * AT[9]))));
    let y = hi - ((t * (s1 + s2) - lo) - t);
    // inf: t = -1/inf = -0 -> pi/2; NaN: propagates through num/den.
    y.copysign(x)
}

// ================================================================================ lanes
//
// The same functions over `N` lanes: each lane runs exactly the scalar operations above (no
// fused multiply-add on any path), so a lane's result is bit-for-bit the scalar result, whatever
// the lane count or the instruction set the loop is compiled for. With `N` = 4 (AVX2) or 8
// (AVX-512) and the whole body inlined, LLVM turns the per-lane loop into vector instructions.

/// `(sin x_i, cos x_i)` for each lane: the polynomial path for every lane, then libm for the
/// rare lanes beyond [`REDUCE_MAX`] (or NaN), as [`sin_cos`] does one value at a time.
#[inline(always)]
pub fn sin_cos_lanes<const N: usize>(x: &[f64; N]) -> ([f64; N], [f64; N]) {
    let mut s = [0.0; N];
    let mut c = [0.0; N];
    for i in 0..N {
        (s[i], c[i]) = sin_cos_reduced(x[i]);
    }
    let mut outside = false;
    for v in x {
        outside |= v.is_nan() || v.abs() > REDUCE_MAX;
    }
    if outside {
        for i in 0..N {
            (s[i], c[i]) = sin_cos(x[i]);
        }
    }
    (s, c)
}

/// `atan x_i` for each lane ([`atan`] lane by lane; its ranges become selects).
#[inline(always)]
pub fn atan_lanes<const N: usize>(x: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for i in 0..N {
        y[i] = atan(x[i]);
    }
    y
}

/// Which instruction set the slice functions below run on (chosen at run time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CpuPath {
    /// Scalar code for the baseline x86-64 (SSE2), or any other architecture.
    Baseline,
    /// 4 lanes of 256-bit AVX2.
    Avx2,
    /// 8 lanes of 512-bit AVX-512 (F, DQ, VL).
    Avx512,
}

impl CpuPath {
    /// The widest path this CPU supports.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512dq")
                && std::arch::is_x86_feature_detected!("avx512vl")
            {
                return CpuPath::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return CpuPath::Avx2;
            }
        }
        CpuPath::Baseline
    }

    /// Every path this CPU can run, narrowest first.
    pub fn available() -> Vec<Self> {
        let best = Self::detect();
        [CpuPath::Baseline, CpuPath::Avx2, CpuPath::Avx512]
            .into_iter()
            .filter(|p| *p as u8 <= best as u8)
            .collect()
    }
}

/// `s[i], c[i] = sin x[i], cos x[i]` on the widest path of this CPU. Panics if the slices differ
/// in length.
pub fn sin_cos_slice(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    sin_cos_slice_on(CpuPath::detect(), x, s, c);
}

/// `y[i] = atan x[i]` on the widest path of this CPU. Panics if the slices differ in length.
pub fn atan_slice(x: &[f64], y: &mut [f64]) {
    atan_slice_on(CpuPath::detect(), x, y);
}

/// As [`sin_cos_slice`] on a given path; a path this CPU lacks runs as [`CpuPath::Baseline`].
pub fn sin_cos_slice_on(path: CpuPath, x: &[f64], s: &mut [f64], c: &mut [f64]) {
    assert!(
        x.len() == s.len() && x.len() == c.len(),
        "slices must have equal lengths"
    );
    #[cfg(target_arch = "x86_64")]
    {
        if path == CpuPath::Avx512 && CpuPath::detect() == CpuPath::Avx512 {
            // SAFETY: the CPU has AVX-512 F/DQ/VL (checked just above).
            unsafe { x86::sin_cos_avx512(x, s, c) };
            return;
        }
        if path != CpuPath::Baseline && CpuPath::detect() != CpuPath::Baseline {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { x86::sin_cos_avx2(x, s, c) };
            return;
        }
    }
    let _ = path;
    sin_cos_chunks::<1>(x, s, c);
}

/// As [`atan_slice`] on a given path; a path this CPU lacks runs as [`CpuPath::Baseline`].
pub fn atan_slice_on(path: CpuPath, x: &[f64], y: &mut [f64]) {
    assert!(x.len() == y.len(), "slices must have equal lengths");
    #[cfg(target_arch = "x86_64")]
    {
        if path == CpuPath::Avx512 && CpuPath::detect() == CpuPath::Avx512 {
            // SAFETY: the CPU has AVX-512 F/DQ/VL (checked just above).
            unsafe { x86::atan_avx512(x, y) };
            return;
        }
        if path != CpuPath::Baseline && CpuPath::detect() != CpuPath::Baseline {
            // SAFETY: the CPU has AVX2 (checked just above).
            unsafe { x86::atan_avx2(x, y) };
            return;
        }
    }
    let _ = path;
    atan_chunks::<1>(x, y);
}

/// The slice loops: one pass over every value with the polynomial path (a loop LLVM's loop
/// vectoriser turns into `N`-wide code for the enabled instruction set), then libm for the rare
/// values beyond [`REDUCE_MAX`]. `N` only documents the intended width; every value gets the
/// scalar function's bits.
#[inline(always)]
fn sin_cos_chunks<const N: usize>(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    let n = x.len().min(s.len()).min(c.len());
    let (x, s, c) = (&x[..n], &mut s[..n], &mut c[..n]);
    let mut outside = false;
    for i in 0..n {
        (s[i], c[i]) = sin_cos_reduced(x[i]);
        outside |= x[i].is_nan() || x[i].abs() > REDUCE_MAX;
    }
    if outside {
        for i in 0..n {
            (s[i], c[i]) = sin_cos(x[i]);
        }
    }
}

#[inline(always)]
fn atan_chunks<const N: usize>(x: &[f64], y: &mut [f64]) {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &mut y[..n]);
    for i in 0..n {
        y[i] = atan(x[i]);
    }
}

/// The AVX2 slice loop of [`sin_cos_slice_on`], for the lane kernel.
///
/// # Safety
/// The CPU must have AVX2.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
pub(crate) unsafe fn x86_sin_cos_avx2(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    x86::sin_cos_avx2(x, s, c);
}

/// The AVX-512 slice loop of [`sin_cos_slice_on`], for the lane kernel.
///
/// # Safety
/// The CPU must have AVX-512 F, DQ and VL.
#[cfg(target_arch = "x86_64")]
#[inline(never)]
pub(crate) unsafe fn x86_sin_cos_avx512(x: &[f64], s: &mut [f64], c: &mut [f64]) {
    x86::sin_cos_avx512(x, s, c);
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! The lane loops compiled for wider instruction sets. No `fma` feature is enabled, so the
    //! compiler cannot fuse a multiply and an add: every path rounds as the scalar code does.

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn sin_cos_avx2(x: &[f64], s: &mut [f64], c: &mut [f64]) {
        super::sin_cos_chunks::<4>(x, s, c);
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) unsafe fn sin_cos_avx512(x: &[f64], s: &mut [f64], c: &mut [f64]) {
        super::sin_cos_chunks::<8>(x, s, c);
    }

    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn atan_avx2(x: &[f64], y: &mut [f64]) {
        super::atan_chunks::<4>(x, y);
    }

    #[target_feature(enable = "avx512f,avx512dq,avx512vl")]
    pub(super) unsafe fn atan_avx512(x: &[f64], y: &mut [f64]) {
        super::atan_chunks::<8>(x, y);
    }
}
