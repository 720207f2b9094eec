//! Counter-based random numbers: every draw is a pure function of `(seed, stream, index)`, so any
//! sample can be recomputed without replaying a stream, in any order, on any thread.

/// SplitMix64 finaliser: a good 64-bit mixing function (Steele, Lea, Flood 2014).
#[inline]
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform in (0, 1) from 53 random bits (never exactly 0).
#[inline]
fn unit_open(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

#[inline]
fn key(seed: u64, stream: u64, index: u64) -> u64 {
    splitmix64(seed ^ splitmix64(stream.wrapping_mul(0xD1B5_4A32_D192_ED03) ^ index))
}

/// A uniform number in (0, 1) that is a pure function of `(seed, stream, index)`.
#[inline]
pub fn counter_uniform(seed: u64, stream: u64, index: u64) -> f64 {
    unit_open(key(seed, stream, index))
}

/// 64 random bits that are a pure function of `(seed, stream, index)` (e.g. a seed to derive).
#[inline]
pub fn counter_u64(seed: u64, stream: u64, index: u64) -> u64 {
    key(seed, stream, index)
}

/// A standard normal that is a pure function of `(seed, stream, index)`. Box–Muller on two
/// hashed uniforms.
#[inline]
pub fn counter_normal(seed: u64, stream: u64, index: u64) -> f64 {
    let k = key(seed, stream, index);
    let u1 = unit_open(k);
    let u2 = unit_open(splitmix64(k));
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}
