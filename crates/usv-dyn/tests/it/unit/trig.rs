//! Unit tests of `usv_dyn::trig` (here, not in the library, so that `cargo test` does not
//! compile the whole library a second time as a test harness).

use usv_dyn::trig::*;

/// Distance in units in the last place (same sign assumed when both are non-zero).
fn ulps(a: f64, b: f64) -> u64 {
    if a == b {
        return 0;
    }
    let ia = a.to_bits() as i64;
    let ib = b.to_bits() as i64;
    let ka = if ia < 0 { i64::MIN - ia } else { ia };
    let kb = if ib < 0 { i64::MIN - ib } else { ib };
    ka.abs_diff(kb)
}

/// A small deterministic generator (splitmix64), so the test needs no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn check_sin_cos(x: f64, worst: &mut u64) {
    let (s, c) = sin_cos(x);
    let (s0, c0) = x.sin_cos();
    let (us, uc) = (ulps(s, s0), ulps(c, c0));
    assert!(
        us <= 1 && uc <= 1,
        "x = {x:e}: sin {s:e} vs {s0:e} ({us} ulp), cos {c:e} vs {c0:e} ({uc} ulp)"
    );
    *worst = (*worst).max(us).max(uc);
}

#[test]
fn sin_cos_within_one_ulp_of_libm() {
    let mut rng = Rng(1);
    let mut worst = 0;
    for &(lo, hi) in &[(-4.0, 4.0), (-100.0, 100.0), (-REDUCE_MAX, REDUCE_MAX), (-1e-3, 1e-3)] {
        for _ in 0..200_000 {
            check_sin_cos(rng.uniform(lo, hi), &mut worst);
        }
    }
    // Near multiples of pi/2 (the reduction's hard cases) and tiny arguments.
    for k in -2000i32..=2000 {
        let m = f64::from(k) * std::f64::consts::FRAC_PI_2;
        let mut x = m;
        for _ in 0..4 {
            check_sin_cos(x, &mut worst);
            x = f64::from_bits(x.to_bits() + 1);
        }
        check_sin_cos(f64::from_bits(m.to_bits().wrapping_sub(1)), &mut worst);
    }
    for e in -1074..0 {
        let x = 2f64.powi(e);
        check_sin_cos(x, &mut worst);
        check_sin_cos(-x, &mut worst);
    }
    // The angles the paper loop asks for: psi and w t on a 1e-3 grid.
    for i in 0..400_000 {
        check_sin_cos(0.5 * f64::from(i) * 1e-3, &mut worst);
    }
    assert!(worst <= 1);
}

#[test]
fn sin_cos_special_values_and_large_arguments() {
    assert_eq!(sin_cos(0.0).0.to_bits(), 0.0f64.to_bits());
    assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
    assert_eq!(sin_cos(0.0).1, 1.0);
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let (s, c) = sin_cos(x);
        assert!(s.is_nan() && c.is_nan(), "{x}");
    }
    // Beyond the reduction bound libm answers, so the result is libm's exactly.
    for x in [REDUCE_MAX * 1.5, 1e10, -3e300] {
        assert_eq!(sin_cos(x), x.sin_cos());
    }
    assert_eq!(sin_cos(REDUCE_MAX).0, sin_cos_reduced(REDUCE_MAX).0);
}

#[test]
fn atan_within_one_ulp_of_libm() {
    let mut rng = Rng(2);
    let mut worst = 0;
    let mut check = |x: f64| {
        let (a, a0) = (atan(x), x.atan());
        let u = ulps(a, a0);
        assert!(u <= 1, "x = {x:e}: {a:e} vs {a0:e} ({u} ulp)");
        worst = worst.max(u);
    };
    for &(lo, hi) in &[(-3.0, 3.0), (-0.5, 0.5), (-1e3, 1e3), (-1e300, 1e300)] {
        for _ in 0..200_000 {
            check(rng.uniform(lo, hi));
        }
    }
    // Every range boundary, both sides, and logarithmically spaced magnitudes.
    for b in [0.4375f64, 0.6875, 1.1875, 2.4375] {
        for d in -3i64..=3 {
            check(f64::from_bits((b.to_bits() as i64 + d) as u64));
            check(-f64::from_bits((b.to_bits() as i64 + d) as u64));
        }
    }
    for e in -1074..1024 {
        check(2f64.powi(e));
        check(-1.7 * 2f64.powi(e - 1));
    }
    assert!(worst <= 1);
    assert_eq!(atan(f64::INFINITY), std::f64::consts::FRAC_PI_2);
    assert_eq!(atan(f64::NEG_INFINITY), -std::f64::consts::FRAC_PI_2);
    assert!(atan(f64::NAN).is_nan());
    assert_eq!(atan(-0.0).to_bits(), (-0.0f64).to_bits());
}

/// Every CPU path and every lane position gives the scalar function's bits.
#[test]
fn lanes_and_cpu_paths_match_the_scalar_functions_bit_for_bit() {
    let mut rng = Rng(3);
    // Mixed magnitudes, including lanes beyond the reduction bound and NaN/inf, so that the
    // libm patch of a chunk is exercised next to polynomial lanes.
    let mut x: Vec<f64> = (0..4099).map(|_| rng.uniform(-50.0, 50.0)).collect();
    for (k, v) in [
        (5, 1e7),
        (17, f64::NAN),
        (18, f64::INFINITY),
        (33, -REDUCE_MAX),
        (64, 3e300),
    ] {
        x[k] = v;
    }
    let paths = CpuPath::available();
    assert!(paths.contains(&CpuPath::Baseline));
    for &path in &[CpuPath::Baseline, CpuPath::Avx2, CpuPath::Avx512] {
        let mut s = vec![0.0; x.len()];
        let mut c = vec![0.0; x.len()];
        let mut a = vec![0.0; x.len()];
        sin_cos_slice_on(path, &x, &mut s, &mut c);
        atan_slice_on(path, &x, &mut a);
        for i in 0..x.len() {
            let (s0, c0) = sin_cos(x[i]);
            assert_eq!(s[i].to_bits(), s0.to_bits(), "{path:?} sin lane {i}, x = {}", x[i]);
            assert_eq!(c[i].to_bits(), c0.to_bits(), "{path:?} cos lane {i}, x = {}", x[i]);
            assert_eq!(
                a[i].to_bits(),
                atan(x[i]).to_bits(),
                "{path:?} atan lane {i}, x = {}",
                x[i]
            );
        }
    }
    // The same value at every position of a chunk.
    for pos in 0..8 {
        let mut lane = [0.25; 8];
        lane[pos] = 1.234_567_890_123;
        let (s, c) = sin_cos_lanes(&lane);
        let (s0, c0) = sin_cos(1.234_567_890_123);
        assert_eq!((s[pos].to_bits(), c[pos].to_bits()), (s0.to_bits(), c0.to_bits()));
    }
}
