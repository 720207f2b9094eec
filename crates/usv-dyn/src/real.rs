//! The number type the plant's equations and the BLF law are written over: one `f64`, or a lane
//! of `N` of them ([`Lanes`]), so that one implementation serves a single run and `N` runs
//! integrated side by side in SIMD registers (see [`crate::sim::lanes`]).
//!
//! Every operation of a lane is the scalar operation applied lane by lane: IEEE-754 adds,
//! multiplies, divisions, square roots, comparisons and selects, and the polynomial
//! [`crate::trig`] functions; no fused multiply-add (Rust never contracts on its own, and no
//! `fma` target feature is enabled). So lane `i` of any computation is bit for bit the scalar
//! computation on lane `i`'s inputs, whatever `N` and whatever instruction set (SSE2, AVX2,
//! AVX-512) the code is compiled for.

use std::fmt::Debug;
use std::ops::{Add, Div, Mul, Neg, Sub};

use nalgebra::Vector3;

use crate::trig;

/// A real number, or a lane of them. Comparisons give a [`Real::Mask`].
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Mul<f64, Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
{
    /// A lane of booleans.
    type Mask: Copy;
    /// Lanes in one value.
    const LANES: usize;
    /// The mask with no lane set.
    const NONE: Self::Mask;

    fn splat(v: f64) -> Self;
    /// Lane 0 (the value itself for `f64`).
    fn first(self) -> f64;
    fn abs(self) -> Self;
    /// `|self|` with the sign of `sign` (`f64::copysign`).
    fn copysign(self, sign: Self) -> Self;
    fn lt(self, other: Self) -> Self::Mask;
    fn gt(self, other: Self) -> Self::Mask;
    fn ge(self, other: Self) -> Self::Mask;
    fn eq(self, other: Self) -> Self::Mask;
    fn is_nan(self) -> Self::Mask;
    fn or(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    fn not(a: Self::Mask) -> Self::Mask;
    /// `m ? a : b`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Whether any lane of `m` is set.
    fn any(m: Self::Mask) -> bool;
    /// `(sin x, cos x)` by [`trig::sin_cos`].
    fn sin_cos(self) -> (Self, Self);
    /// `f64::clamp(self, -lim, lim)` for `lim > 0`: NaN stays NaN.
    #[inline(always)]
    fn clamp_sym(self, lim: Self) -> Self {
        let x = Self::select(self.lt(-lim), -lim, self);
        Self::select(x.gt(lim), lim, x)
    }
    /// `0` where finite, NaN elsewhere (`inf - inf`, `NaN - NaN`): a sum of these is 0 iff every
    /// term is finite, one test for many values.
    #[inline(always)]
    #[allow(clippy::eq_op)]
    fn nan_unless_finite(self) -> Self {
        self - self
    }
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;
    const NONE: bool = false;

    #[inline(always)]
    fn splat(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn first(self) -> f64 {
        self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        f64::copysign(self, sign)
    }
    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }
    #[inline(always)]
    fn gt(self, other: Self) -> bool {
        self > other
    }
    #[inline(always)]
    fn ge(self, other: Self) -> bool {
        self >= other
    }
    #[inline(always)]
    fn eq(self, other: Self) -> bool {
        self == other
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn or(a: bool, b: bool) -> bool {
        a | b
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn not(a: bool) -> bool {
        !a
    }
    #[inline(always)]
    fn select(m: bool, a: Self, b: Self) -> Self {
        if m {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn any(m: bool) -> bool {
        m
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        trig::sin_cos(self)
    }
}

/// `N` values side by side. Aligned so that a lane is one vector register (4: AVX2, 8: AVX-512).
#[derive(Clone, Copy, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const N: usize>(pub [f64; N]);

impl<const N: usize> Debug for Lanes<N> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

// Index loops over `0..N` are the shape LLVM's loop vectoriser turns into lane-wide code.
#[allow(clippy::needless_range_loop)]
impl<const N: usize> Lanes<N> {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f(self.0[i]);
        }
        Lanes(out)
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = f(self.0[i], o.0[i]);
        }
        Lanes(out)
    }
    #[inline(always)]
    fn cmp(self, o: Self, f: impl Fn(f64, f64) -> bool) -> [bool; N] {
        let mut out = [false; N];
        for i in 0..N {
            out[i] = f(self.0[i], o.0[i]);
        }
        out
    }
}

macro_rules! lane_op {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const N: usize> $trait for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: Self) -> Self {
                self.zip(o, |a, b| a $op b)
            }
        }
        impl<const N: usize> $trait<f64> for Lanes<N> {
            type Output = Self;
            #[inline(always)]
            fn $method(self, o: f64) -> Self {
                self.map(|a| a $op o)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl<const N: usize> Neg for Lanes<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

#[allow(clippy::needless_range_loop)]
impl<const N: usize> Real for Lanes<N> {
    type Mask = [bool; N];
    const LANES: usize = N;
    const NONE: [bool; N] = [false; N];

    #[inline(always)]
    fn splat(v: f64) -> Self {
        Lanes([v; N])
    }
    #[inline(always)]
    fn first(self) -> f64 {
        self.0[0]
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn copysign(self, sign: Self) -> Self {
        self.zip(sign, f64::copysign)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> [bool; N] {
        self.cmp(o, |a, b| a < b)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> [bool; N] {
        self.cmp(o, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> [bool; N] {
        self.cmp(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> [bool; N] {
        self.cmp(o, |a, b| a == b)
    }
    #[inline(always)]
    fn is_nan(self) -> [bool; N] {
        self.cmp(self, |a, _| a.is_nan())
    }
    #[inline(always)]
    fn or(a: [bool; N], b: [bool; N]) -> [bool; N] {
        std::array::from_fn(|i| a[i] | b[i])
    }
    #[inline(always)]
    fn and(a: [bool; N], b: [bool; N]) -> [bool; N] {
        std::array::from_fn(|i| a[i] & b[i])
    }
    #[inline(always)]
    fn not(a: [bool; N]) -> [bool; N] {
        std::array::from_fn(|i| !a[i])
    }
    #[inline(always)]
    fn select(m: [bool; N], a: Self, b: Self) -> Self {
        let mut out = [0.0; N];
        for i in 0..N {
            out[i] = if m[i] { a.0[i] } else { b.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn any(m: [bool; N]) -> bool {
        let mut r = false;
        for v in m {
            r |= v;
        }
        r
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = trig::sin_cos_lanes(&self.0);
        (Lanes(s), Lanes(c))
    }
}

/// A 3-vector of [`Real`]s: the arithmetic the law and the plant need, in the operation order
/// of the nalgebra code it replaces (`dot` is `(a0 b0 + a1 b1) + a2 b2`), so scalar results are
/// unchanged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3<T>(pub [T; 3]);

impl<T: Real> V3<T> {
    #[inline(always)]
    pub fn new(a: T, b: T, c: T) -> Self {
        V3([a, b, c])
    }
    #[inline(always)]
    pub fn splat(v: [f64; 3]) -> Self {
        V3(v.map(T::splat))
    }
    #[inline(always)]
    pub fn zeros() -> Self {
        V3([T::splat(0.0); 3])
    }
    #[inline(always)]
    pub fn map(self, f: impl Fn(T) -> T) -> Self {
        V3([f(self.0[0]), f(self.0[1]), f(self.0[2])])
    }
    /// Component-wise product.
    #[inline(always)]
    pub fn cmul(self, o: Self) -> Self {
        V3([self.0[0] * o.0[0], self.0[1] * o.0[1], self.0[2] * o.0[2]])
    }
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        self.0[0] * o.0[0] + self.0[1] * o.0[1] + self.0[2] * o.0[2]
    }
    #[inline(always)]
    pub fn norm_squared(self) -> T {
        self.dot(self)
    }
}

impl V3<f64> {
    #[inline(always)]
    pub fn of(v: &Vector3<f64>) -> Self {
        V3([v[0], v[1], v[2]])
    }
    #[inline(always)]
    pub fn to_vector(self) -> Vector3<f64> {
        Vector3::new(self.0[0], self.0[1], self.0[2])
    }
}

impl<T: Real> std::ops::Index<usize> for V3<T> {
    type Output = T;
    #[inline(always)]
    fn index(&self, i: usize) -> &T {
        &self.0[i]
    }
}

impl<T: Real> std::ops::IndexMut<usize> for V3<T> {
    #[inline(always)]
    fn index_mut(&mut self, i: usize) -> &mut T {
        &mut self.0[i]
    }
}

impl<T: Real> Add for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        V3([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl<T: Real> Sub for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        V3([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

/// `v * s`.
impl<T: Real> Mul<T> for V3<T> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: T) -> Self {
        self.map(|a| a * s)
    }
}

/// Lane `i` of a structure of lanes, read and written as the structure of scalars it packs:
/// how a run enters and leaves its lane of a batch.
pub trait Lane<const N: usize> {
    /// The same structure over `f64`.
    type One;
    fn get(&self, i: usize) -> Self::One;
    fn set(&mut self, i: usize, v: &Self::One);
    /// Every lane set to `v`.
    fn splat_from(v: &Self::One) -> Self;
}

impl<const N: usize> Lane<N> for Lanes<N> {
    type One = f64;
    #[inline(always)]
    fn get(&self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set(&mut self, i: usize, v: &f64) {
        self.0[i] = *v;
    }
    #[inline(always)]
    fn splat_from(v: &f64) -> Self {
        Lanes([*v; N])
    }
}

impl<const N: usize> Lane<N> for V3<Lanes<N>> {
    type One = V3<f64>;
    #[inline(always)]
    fn get(&self, i: usize) -> V3<f64> {
        V3(self.0.map(|c| c.0[i]))
    }
    #[inline(always)]
    fn set(&mut self, i: usize, v: &V3<f64>) {
        for k in 0..3 {
            self.0[k].0[i] = v.0[k];
        }
    }
    #[inline(always)]
    fn splat_from(v: &V3<f64>) -> Self {
        V3(v.0.map(Lanes::splat))
    }
}

/// Implements [`Lane`] for a structure `$name<T>` whose fields are all `T` or `V3<T>`.
#[macro_export]
#[doc(hidden)]
macro_rules! lane_struct {
    ($name:ident { $($f:ident),* $(,)? }) => {
        impl<const N: usize> $crate::real::Lane<N> for $name<$crate::real::Lanes<N>> {
            type One = $name<f64>;
            #[inline(always)]
            fn get(&self, i: usize) -> $name<f64> {
                $name { $($f: $crate::real::Lane::<N>::get(&self.$f, i)),* }
            }
            #[inline(always)]
            fn set(&mut self, i: usize, v: &$name<f64>) {
                $($crate::real::Lane::<N>::set(&mut self.$f, i, &v.$f);)*
            }
            #[inline(always)]
            fn splat_from(v: &$name<f64>) -> Self {
                $name { $($f: $crate::real::Lane::<N>::splat_from(&v.$f)),* }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_are_the_scalar_operations() {
        let a = Lanes([1.5, -2.0, f64::NAN, 0.0]);
        let b = Lanes([0.25, 3.0, 1.0, -0.0]);
        for i in 0..4 {
            let (x, y) = (a.0[i], b.0[i]);
            assert_eq!((a + b).0[i].to_bits(), (x + y).to_bits());
            assert_eq!((a * b).0[i].to_bits(), (x * y).to_bits());
            assert_eq!((a / b).0[i].to_bits(), (x / y).to_bits());
            assert_eq!((a - b).0[i].to_bits(), (x - y).to_bits());
            assert_eq!(a.clamp_sym(Lanes::splat(1.0)).0[i].to_bits(), {
                let v = x.clamp_sym(1.0);
                v.to_bits()
            });
            assert_eq!(a.lt(b)[i], x < y);
            assert_eq!(<Lanes<4> as Real>::is_nan(a)[i], x.is_nan());
        }
        assert!(Lanes::<4>::any(a.is_nan()));
        assert!(!Lanes::<4>::any(b.is_nan()));
    }

    #[test]
    fn clamp_sym_is_f64_clamp() {
        for x in [
            -5.0,
            -1.0,
            -0.5,
            -0.0,
            0.0,
            0.5,
            1.0,
            5.0,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(x.clamp_sym(1.0).to_bits(), x.clamp(-1.0, 1.0).to_bits(), "{x}");
        }
        assert!(f64::NAN.clamp_sym(1.0).is_nan());
    }

    #[test]
    fn v3_dot_is_nalgebras() {
        let a = Vector3::new(0.1, -7.3e3, 2.2e-5);
        let b = Vector3::new(3.3, 0.7, -9.1e8);
        assert_eq!(V3::of(&a).dot(V3::of(&b)).to_bits(), a.dot(&b).to_bits());
        assert_eq!(V3::of(&a).norm_squared().to_bits(), a.norm_squared().to_bits());
    }
}
