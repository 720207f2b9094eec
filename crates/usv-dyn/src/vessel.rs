//! The 3-DOF vessel model, eq. (4)/(5) of the paper:
//!
//! ```text
//! eta' = J(psi) nu
//! M nu' + C(nu) nu + D(nu) nu + g(eta) = sat(tau) + H
//! ```
//!
//! with `eta = [x, y, psi]` (earth frame) and `nu = [u, v, r]` (body frame). For a surface
//! vessel in the horizontal plane the restoring term is `g(eta) = 0`, which is what this crate
//! uses.
//!
//! Hydrodynamic coefficients follow the naming of the paper (and of Skjetne, Smogeli and
//! Fossen, 2004): `X_u` is the linear surge damping derivative, `X_uu` the `|u|u` one, `Y_rv` the
//! `|r|v` one, `X_du` the added mass in surge (the paper writes `X_{\dot u}`), and so on.

use nalgebra::{Matrix3, Vector3};

use crate::error::{check, Result, UsvError};
use crate::real::{Real, V3};

/// Rotation from body to earth frame, `J(psi)` (eq. 4). `sin`/`cos` from [`crate::trig`].
#[inline]
pub fn rotation(psi: f64) -> Matrix3<f64> {
    Rot::new(psi).matrix()
}

/// `J(psi) = [[c, -s, 0], [s, c, 0], [0, 0, 1]]` held as `(c, s)`: its products with a vector
/// written on that structure (a dense `Matrix3` product cannot drop the zeros: `0 * x` is not
/// `0` for every IEEE `x`). The results are those of the dense product, bit for bit. Over any
/// [`Real`]: one rotation, or a lane of them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rot<T = f64> {
    /// `cos psi`.
    pub c: T,
    /// `sin psi`.
    pub s: T,
}

/// Largest `|psi - psi0|` for which [`Rot::near`] uses angle addition.
pub const NEAR_MAX: f64 = 0.0625;

impl<T: Real> Rot<T> {
    /// `J(psi)` for the heading `psi` (rad), `sin`/`cos` by [`Real::sin_cos`].
    #[inline(always)]
    pub fn new(psi: T) -> Self {
        let (s, c) = psi.sin_cos();
        Rot { c, s }
    }

    /// `J(psi)` from `base = J(psi0)` by angle addition, `sin(psi0 + d) = s0 cos d + c0 sin d`,
    /// with `sin d`, `cos d - 1` from their Taylor series (to `d^9`, `d^10`: truncation below
    /// 1e-20 for `|d| <= NEAR_MAX`); a fresh [`Rot::new`] when `|d|` is larger. Within about 2 ulp
    /// of the exact value (one more rounding than [`crate::trig::sin_cos`]); a pure function of
    /// `(psi, psi0, base)`, so every caller gets the same bits for the same inputs. The RK4
    /// stages use it around the step's first stage: one `sin_cos` of `psi` per step instead of
    /// four.
    #[inline(always)]
    pub fn near(psi: T, psi0: T, base: &Rot<T>) -> Self {
        let d = psi - psi0;
        let far = T::or(d.is_nan(), d.abs().gt(T::splat(NEAR_MAX)));
        if T::LANES == 1 && T::any(far) {
            return Rot::new(psi);
        }
        let z = d * d;
        let sd = d + d * z * (z * (z * (z * (1.0 / 362_880.0) + (-1.0 / 5040.0)) + 1.0 / 120.0) + (-1.0 / 6.0));
        let cd1 =
            z * (z * (z * (z * (z * (-1.0 / 3_628_800.0) + 1.0 / 40_320.0) + (-1.0 / 720.0)) + 1.0 / 24.0) + (-0.5));
        let (c0, s0) = (base.c, base.s);
        let near = Rot {
            c: c0 + (c0 * cd1 - s0 * sd),
            s: s0 + (s0 * cd1 + c0 * sd),
        };
        if T::any(far) {
            let fresh = Rot::new(psi);
            return Rot {
                c: T::select(far, fresh.c, near.c),
                s: T::select(far, fresh.s, near.s),
            };
        }
        near
    }

    /// `J v`.
    #[inline(always)]
    pub fn rotate(&self, v: V3<T>) -> V3<T> {
        let (c, s) = (self.c, self.s);
        V3::new(c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
    }

    /// `J^T v`.
    #[inline(always)]
    pub fn rotate_t(&self, v: V3<T>) -> V3<T> {
        let (c, s) = (self.c, self.s);
        V3::new(c * v[0] + s * v[1], c * v[1] - s * v[0], v[2])
    }
}

impl Rot<f64> {
    /// Largest `|psi - psi0|` for which [`Rot::near`] uses angle addition.
    pub const NEAR_MAX: f64 = NEAR_MAX;

    /// The `(c, s)` of a matrix made by [`rotation`].
    #[inline]
    pub fn of(j: &Matrix3<f64>) -> Self {
        Rot {
            c: j[(0, 0)],
            s: j[(1, 0)],
        }
    }

    /// The dense `J(psi)`, as [`rotation`] returns it.
    #[inline]
    pub fn matrix(&self) -> Matrix3<f64> {
        let (c, s) = (self.c, self.s);
        Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
    }

    /// `J v`.
    #[inline]
    pub fn apply(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotate(V3::of(v)).to_vector()
    }

    /// `J^T v`.
    #[inline]
    pub fn apply_t(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.rotate_t(V3::of(v)).to_vector()
    }
}

/// `S` with `J'(psi) = r J(psi) S` (used for the time derivative of the virtual control).
#[inline]
pub fn skew_z() -> Matrix3<f64> {
    Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
}

/// Which Coriolis–centripetal matrix to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum CoriolisForm {
    /// The standard skew-symmetric form (Fossen):
    /// `C = [[0, 0, -m22 v - m23 r], [0, 0, m11 u], [m22 v + m23 r, -m11 u, 0]]`,
    /// so that `nu^T C(nu) nu = 0`. Default.
    #[default]
    SkewSymmetric,
    /// The matrix exactly as printed under Figure 4 of the paper, with its two sign typos:
    /// `c13 = (-m - Y_dv) v - (m x_g - Y_dr) r` and `c32 = +(m - X_du) u`. Not skew-symmetric:
    /// it injects energy. Offered only to study the erratum.
    Printed,
}

/// Named hydrodynamic and rigid-body parameters of a 3-DOF surface vessel.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct VesselParams {
    /// Mass m (kg).
    pub m: f64,
    /// Yaw moment of inertia I_z (kg m^2).
    pub iz: f64,
    /// Longitudinal centre of gravity x_g (m).
    pub xg: f64,
    // Added mass (the paper writes X_{\dot u} etc.).
    /// Surge added mass X_du (the paper's `X_{\dot u}`; kg). `m11 = m - X_du` in `M`.
    pub x_du: f64,
    /// Sway added mass Y_dv (kg). `m22 = m - Y_dv` in `M`.
    pub y_dv: f64,
    /// Sway-yaw added mass Y_dr (kg m). `m23 = m x_g - Y_dr` in `M`.
    pub y_dr: f64,
    /// Yaw-sway added mass N_dv (kg m). `m32 = m x_g - N_dv` in `M`; [`VesselParams::validate`]
    /// requires `n_dv == y_dr` (symmetric `M`; the paper prints `m32 = m x_g - Y_dr`).
    pub n_dv: f64,
    /// Yaw added moment of inertia N_dr (kg m^2). `m33 = I_z - N_dr` in `M`.
    pub n_dr: f64,
    // Surge damping: d11 = -X_u - X_uu |u| - X_uuu u^2.
    /// Linear surge damping X_u (N s/m), in `d11`.
    pub x_u: f64,
    /// Quadratic surge damping X_uu, the `|u| u` term (N s^2/m^2), in `d11`.
    pub x_uu: f64,
    /// Cubic surge damping X_uuu, the `u^3` term (N s^3/m^3), in `d11`.
    pub x_uuu: f64,
    // Sway damping: d22 = -Y_v - Y_vv |v| - Y_rv |r|, d23 = -Y_r - Y_vr |v| - Y_rr |r|.
    /// Linear sway damping Y_v (N s/m), in `d22`.
    pub y_v: f64,
    /// Sway damping Y_vv, the `|v| v` term (N s^2/m^2), in `d22`.
    pub y_vv: f64,
    /// Sway damping Y_rv, the `|r| v` term (N s^2/m), in `d22`.
    pub y_rv: f64,
    /// Linear sway damping due to yaw rate Y_r (N s), in `d23`.
    pub y_r: f64,
    /// Sway damping Y_vr, the `|v| r` term (N s^2/m), in `d23`.
    pub y_vr: f64,
    /// Sway damping Y_rr, the `|r| r` term (N s^2), in `d23`.
    pub y_rr: f64,
    // Yaw damping: d32 = -N_v - N_vv |v| - N_rv |r|, d33 = -N_r - N_vr |v| - N_rr |r|.
    /// Linear yaw damping due to sway N_v (N s), in `d32`.
    pub n_v: f64,
    /// Yaw damping N_vv, the `|v| v` term (N s^2/m), in `d32`.
    pub n_vv: f64,
    /// Yaw damping N_rv, the `|r| v` term (N s^2), in `d32`.
    pub n_rv: f64,
    /// Linear yaw damping N_r (N m s), in `d33`.
    pub n_r: f64,
    /// Yaw damping N_vr, the `|v| r` term (N s^2), in `d33`.
    pub n_vr: f64,
    /// Yaw damping N_rr, the `|r| r` term (N m s^2), in `d33`.
    pub n_rr: f64,
}

impl VesselParams {
    /// CyberShip II exactly as printed in the paper (list under Figure 4).
    ///
    /// Beware: this set is **anti-damped in yaw**. With `N_r = 4`, `N_vr = 0.5`, `N_rr = 0.8`,
    /// `d33 = -N_r - N_vr |v| - N_rr |r| <= -4` everywhere, so the open-loop plant is unstable and
    /// `nu^T D(nu) nu < 0` on much of the velocity space. `m, I_z, x_g`, the added masses and the
    /// surge terms agree with Skjetne et al. (2004); `Y_v, Y_vv, Y_r, N_v, N_vv` come from another
    /// circulating set; `Y_rv, Y_vr, Y_rr, N_rv, N_r, N_vr, N_rr` match no published set (mostly
    /// flipped signs). Use [`VesselParams::cybership2_skjetne2004`] for the published model.
    pub fn cybership2_paper() -> Self {
        VesselParams {
            m: 23.8,
            iz: 1.76,
            xg: 0.046,
            x_du: -2.0,
            y_dv: -10.0,
            y_dr: 0.0, // printed as "-0"
            n_dv: 0.0,
            n_dr: -1.0,
            x_u: -0.7225,
            x_uu: -1.3274,
            x_uuu: -5.8664,
            y_v: -0.8612,
            y_vv: -36.2823,
            y_rv: 2.0,
            y_r: 0.1079,
            y_vr: 1.0,
            y_rr: 3.0,
            n_v: 0.1052,
            n_vv: 5.0437,
            n_rv: 5.0,
            n_r: 4.0,
            n_vr: 0.5,
            n_rr: 0.8,
        }
    }

    /// CyberShip II as published by Skjetne, Smogeli and Fossen, "A nonlinear ship manoeuvering
    /// model: identification and adaptive control with experiments for a model ship", Modeling,
    /// Identification and Control 25(1), 2004. Damped in every axis (`d11, d22, d33 > 0`), though
    /// the sway–yaw coupling (`d23 != d32`) makes `D` non-symmetric.
    pub fn cybership2_skjetne2004() -> Self {
        VesselParams {
            m: 23.8,
            iz: 1.76,
            xg: 0.046,
            x_du: -2.0,
            y_dv: -10.0,
            y_dr: 0.0,
            n_dv: 0.0,
            n_dr: -1.0,
            x_u: -0.72253,
            x_uu: -1.32742,
            x_uuu: -5.86643,
            y_v: -0.88965,
            y_vv: -36.47287,
            y_rv: -0.805,
            y_r: -7.250,
            y_vr: -0.845,
            y_rr: -3.450,
            n_v: 0.03130,
            n_vv: 3.95645,
            n_rv: 0.130,
            n_r: -1.900,
            n_vr: 0.080,
            n_rr: -0.750,
        }
    }

    /// Check every field is finite and that `M` is symmetric positive definite.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        let fields: [(&str, f64); 23] = [
            ("m", self.m),
            ("iz", self.iz),
            ("xg", self.xg),
            ("x_du", self.x_du),
            ("y_dv", self.y_dv),
            ("y_dr", self.y_dr),
            ("n_dv", self.n_dv),
            ("n_dr", self.n_dr),
            ("x_u", self.x_u),
            ("x_uu", self.x_uu),
            ("x_uuu", self.x_uuu),
            ("y_v", self.y_v),
            ("y_vv", self.y_vv),
            ("y_rv", self.y_rv),
            ("y_r", self.y_r),
            ("y_vr", self.y_vr),
            ("y_rr", self.y_rr),
            ("n_v", self.n_v),
            ("n_vv", self.n_vv),
            ("n_rv", self.n_rv),
            ("n_r", self.n_r),
            ("n_vr", self.n_vr),
            ("n_rr", self.n_rr),
        ];
        let (_, max) = crate::error::SQUARED_PARAMETER_RANGE;
        for (name, v) in fields {
            check::finite(&format!("{prefix}{name}"), v)?;
            // Products of three coefficients (det M, M^-1) must stay within the 64-bit range.
            if v.abs() > max {
                return Err(UsvError::invalid(
                    format!("{prefix}{name}"),
                    v,
                    format!("|{name}| must not exceed {max:e} (products of coefficients enter M^-1)"),
                ));
            }
        }
        check::squarable(&format!("{prefix}m"), self.m)?;
        check::squarable(&format!("{prefix}iz"), self.iz)?;
        if self.y_dr != self.n_dv {
            return Err(UsvError::invalid(
                format!("{prefix}n_dv"),
                self.n_dv,
                format!("M must be symmetric: n_dv must equal y_dr = {}", self.y_dr),
            ));
        }
        let mm = self.mass_matrix();
        // Sylvester's criterion on the symmetric M.
        let d1 = mm[(0, 0)];
        let d2 = mm[(1, 1)];
        let det23 = mm[(1, 1)] * mm[(2, 2)] - mm[(1, 2)] * mm[(2, 1)];
        if d1.is_nan() || d1 <= 0.0 {
            return Err(UsvError::invalid(
                format!("{prefix}x_du"),
                self.x_du,
                format!("M must be positive definite: m - x_du = {d1} <= 0"),
            ));
        }
        if !(d2 > 0.0 && det23 > 0.0) {
            return Err(UsvError::invalid(
                format!("{prefix}n_dr"),
                self.n_dr,
                "M must be positive definite: the sway-yaw block (m - y_dv, m xg - y_dr; m xg - n_dv, iz - n_dr) is not",
            ));
        }
        Ok(())
    }

    /// Inertia matrix `M = M_RB + M_A` (rigid body plus added mass).
    pub fn mass_matrix(&self) -> Matrix3<f64> {
        let m11 = self.m - self.x_du;
        let m22 = self.m - self.y_dv;
        let m23 = self.m * self.xg - self.y_dr;
        let m32 = self.m * self.xg - self.n_dv;
        let m33 = self.iz - self.n_dr;
        Matrix3::new(m11, 0.0, 0.0, 0.0, m22, m23, 0.0, m32, m33)
    }

    /// Damping matrix `D(nu)` as printed in the paper (the printed form of D has no typo).
    pub fn damping(&self, nu: &Vector3<f64>) -> Matrix3<f64> {
        let (u, v, r) = (nu[0], nu[1], nu[2]);
        let (au, av, ar) = (u.abs(), v.abs(), r.abs());
        let d11 = -self.x_u - self.x_uu * au - self.x_uuu * u * u;
        let d22 = -self.y_v - self.y_vv * av - self.y_rv * ar;
        let d23 = -self.y_r - self.y_vr * av - self.y_rr * ar;
        let d32 = -self.n_v - self.n_vv * av - self.n_rv * ar;
        let d33 = -self.n_r - self.n_vr * av - self.n_rr * ar;
        Matrix3::new(d11, 0.0, 0.0, 0.0, d22, d23, 0.0, d32, d33)
    }

    /// Does `nu^T D(nu) nu > 0` hold on the box `|nu_i| <= half_width_i`? Checked on a regular
    /// grid of `n` points per axis (`n >= 2`, origin excluded). A check on a grid, not a proof.
    pub fn dissipativity(&self, half_width: &Vector3<f64>, n: usize) -> Result<Dissipativity> {
        check::positive3("half_width", half_width)?;
        if !(2..=201).contains(&n) {
            return Err(UsvError::invalid("n", n, "grid points per axis must lie in 2..=201"));
        }
        let mut report = Dissipativity {
            min_ratio: f64::INFINITY,
            argmin: Vector3::zeros(),
            min_diag: [f64::INFINITY; 3],
        };
        let step = |i: usize, k: usize| -half_width[k] + 2.0 * half_width[k] * (i as f64) / ((n - 1) as f64);
        for i in 0..n {
            for j in 0..n {
                for l in 0..n {
                    let nu = Vector3::new(step(i, 0), step(j, 1), step(l, 2));
                    let d = self.damping(&nu);
                    if !d.iter().all(|x| x.is_finite()) {
                        return Err(UsvError::invalid(
                            "half_width",
                            format!("[{:e}, {:e}, {:e}]", half_width[0], half_width[1], half_width[2]),
                            format!("D(nu) overflows at nu = [{:e}, {:e}, {:e}]", nu[0], nu[1], nu[2]),
                        ));
                    }
                    for k in 0..3 {
                        report.min_diag[k] = report.min_diag[k].min(d[(k, k)]);
                    }
                    // nu^T D nu / |nu|^2 = w^T D w / |w|^2 with w = nu / max|nu_i|: no square of
                    // nu is formed, so neither tiny nor huge boxes underflow or overflow.
                    let scale = nu.amax();
                    if scale == 0.0 {
                        continue;
                    }
                    let w = nu / scale;
                    let ratio = w.dot(&(d * w)) / w.norm_squared();
                    if ratio < report.min_ratio {
                        report.min_ratio = ratio;
                        report.argmin = nu;
                    }
                }
            }
        }
        Ok(report)
    }
}

/// Result of [`VesselParams::dissipativity`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dissipativity {
    /// Smallest `nu^T D(nu) nu / |nu|^2` on the grid.
    pub min_ratio: f64,
    /// Where it is reached.
    pub argmin: Vector3<f64>,
    /// Smallest diagonal damping `d_ii(nu)` on the grid, per axis (negative = anti-damped).
    pub min_diag: [f64; 3],
}

impl Dissipativity {
    /// `true` iff `nu^T D(nu) nu > 0` at every non-zero grid point.
    pub fn is_dissipative(&self) -> bool {
        self.min_ratio > 0.0
    }
}

/// A vessel ready to simulate: parameters with `M` and `M^-1` precomputed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vessel {
    params: VesselParams,
    coriolis: CoriolisForm,
    m: Matrix3<f64>,
    m_inv: Matrix3<f64>,
    k: VesselCoeffs<f64>,
}

impl Vessel {
    /// Validate the parameters and precompute `M^-1`.
    pub fn new(params: VesselParams) -> Result<Self> {
        Self::with_coriolis(params, CoriolisForm::SkewSymmetric)
    }

    /// As [`Vessel::new`], with a chosen Coriolis form.
    pub fn with_coriolis(params: VesselParams, coriolis: CoriolisForm) -> Result<Self> {
        params.validate("vessel.")?;
        let m = params.mass_matrix();
        let m_inv = m
            .try_inverse()
            .ok_or_else(|| UsvError::invalid("vessel.m", params.m, "mass matrix M is singular"))?;
        Ok(Vessel {
            params,
            coriolis,
            m,
            m_inv,
            k: VesselCoeffs::new(&params, &m, &m_inv),
        })
    }

    /// The validated parameters.
    pub fn params(&self) -> &VesselParams {
        &self.params
    }
    /// The Coriolis form [`Vessel::coriolis`] and [`Vessel::forces`] use.
    pub fn coriolis_form(&self) -> CoriolisForm {
        self.coriolis
    }
    /// `M`.
    pub fn mass(&self) -> &Matrix3<f64> {
        &self.m
    }
    /// `M^-1`.
    pub fn mass_inv(&self) -> &Matrix3<f64> {
        &self.m_inv
    }
    /// The coefficients of eq. (5) as the generic code ([`VesselCoeffs`]) uses them.
    pub fn coeffs(&self) -> &VesselCoeffs<f64> {
        &self.k
    }

    /// Coriolis–centripetal matrix `C(nu)` in the configured form.
    pub fn coriolis(&self, nu: &Vector3<f64>) -> Matrix3<f64> {
        let (u, v, r) = (nu[0], nu[1], nu[2]);
        let m11 = self.m[(0, 0)];
        let m22 = self.m[(1, 1)];
        let m23 = self.m[(1, 2)];
        let a = m22 * v + m23 * r;
        match self.coriolis {
            CoriolisForm::SkewSymmetric => Matrix3::new(0.0, 0.0, -a, 0.0, 0.0, m11 * u, a, -m11 * u, 0.0),
            CoriolisForm::Printed => {
                let p = &self.params;
                let c13 = (-p.m - p.y_dv) * v - (p.m * p.xg - p.y_dr) * r;
                Matrix3::new(0.0, 0.0, c13, 0.0, 0.0, m11 * u, a, m11 * u, 0.0)
            }
        }
    }

    /// `D(nu)`.
    pub fn damping(&self, nu: &Vector3<f64>) -> Matrix3<f64> {
        self.params.damping(nu)
    }

    /// `n(nu) = C(nu) nu + D(nu) nu + g(eta)` with `g = 0`: the non-inertial forces of eq. (4)
    /// ([`VesselCoeffs::forces`]; equal to `(C(nu) + D(nu)) nu`, see the tests).
    #[inline(always)]
    pub fn forces(&self, nu: &Vector3<f64>) -> Vector3<f64> {
        self.k.forces(self.coriolis, V3::of(nu)).to_vector()
    }

    /// `dn/dnu`, the Jacobian of [`Vessel::forces`] ([`VesselCoeffs::forces_jacobian`]).
    pub fn forces_jacobian(&self, nu: &Vector3<f64>) -> Matrix3<f64> {
        self.k.forces_jacobian(self.coriolis, nu)
    }

    /// `M v` on the sparsity of `M` (surge decoupled from the sway-yaw block).
    #[inline]
    pub fn mul_mass(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.k.mul_mass(V3::of(v)).to_vector()
    }

    /// `M^-1 v` (same sparsity as `M`).
    #[inline]
    pub fn mul_mass_inv(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.k.mul_mass_inv(V3::of(v)).to_vector()
    }

    /// `nu' = M^-1 (tau + H - C(nu) nu - D(nu) nu - g)`, eq. (5). `tau` is the force actually
    /// applied (already saturated).
    #[inline(always)]
    pub fn acceleration(&self, nu: &Vector3<f64>, tau: &Vector3<f64>, h: &Vector3<f64>) -> Vector3<f64> {
        self.acceleration_with_forces(&self.forces(nu), tau, h)
    }

    /// Eq. (5) with `n = C(nu) nu + D(nu) nu` already computed (by [`Vessel::forces`]).
    #[inline(always)]
    pub fn acceleration_with_forces(&self, n: &Vector3<f64>, tau: &Vector3<f64>, h: &Vector3<f64>) -> Vector3<f64> {
        self.k
            .acceleration_with_forces(V3::of(n), V3::of(tau), V3::of(h))
            .to_vector()
    }
}

/// The entries of `M`, `M^-1`, `C` and `D` that eq. (5) uses, over any [`Real`]: the one
/// implementation of the kinetics, for one vessel (`T = f64`, inside [`Vessel`]) and for a lane
/// of vessels ([`crate::sim::lanes`]). Names as in [`VesselParams`]; `mIJ`, `iIJ` are entries of
/// `M` and `M^-1`; `c13v`, `c13r` the printed Coriolis form's `C_13 = c13v v - c13r r`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VesselCoeffs<T> {
    /// `M_11 = m - X_du` (kg).
    pub m11: T,
    /// `M_22 = m - Y_dv` (kg).
    pub m22: T,
    /// `M_23 = m x_g - Y_dr` (kg m).
    pub m23: T,
    /// `M_32 = m x_g - N_dv` (kg m).
    pub m32: T,
    /// `M_33 = I_z - N_dr` (kg m^2).
    pub m33: T,
    /// `(M^-1)_11` (1/kg).
    pub i11: T,
    /// `(M^-1)_22` (1/kg).
    pub i22: T,
    /// `(M^-1)_23` (1/(kg m)).
    pub i23: T,
    /// `(M^-1)_32` (1/(kg m)).
    pub i32: T,
    /// `(M^-1)_33` (1/(kg m^2)).
    pub i33: T,
    /// `-m - Y_dv` (kg): the factor of `v` in the printed `C_13` ([`CoriolisForm::Printed`] only).
    pub c13v: T,
    /// `m x_g - Y_dr` (kg m): the factor of `-r` in the printed `C_13` ([`CoriolisForm::Printed`]
    /// only).
    pub c13r: T,
    /// [`VesselParams::x_u`] (N s/m).
    pub x_u: T,
    /// [`VesselParams::x_uu`] (N s^2/m^2).
    pub x_uu: T,
    /// [`VesselParams::x_uuu`] (N s^3/m^3).
    pub x_uuu: T,
    /// [`VesselParams::y_v`] (N s/m).
    pub y_v: T,
    /// [`VesselParams::y_vv`] (N s^2/m^2).
    pub y_vv: T,
    /// [`VesselParams::y_rv`] (N s^2/m).
    pub y_rv: T,
    /// [`VesselParams::y_r`] (N s).
    pub y_r: T,
    /// [`VesselParams::y_vr`] (N s^2/m).
    pub y_vr: T,
    /// [`VesselParams::y_rr`] (N s^2).
    pub y_rr: T,
    /// [`VesselParams::n_v`] (N s).
    pub n_v: T,
    /// [`VesselParams::n_vv`] (N s^2/m).
    pub n_vv: T,
    /// [`VesselParams::n_rv`] (N s^2).
    pub n_rv: T,
    /// [`VesselParams::n_r`] (N m s).
    pub n_r: T,
    /// [`VesselParams::n_vr`] (N s^2).
    pub n_vr: T,
    /// [`VesselParams::n_rr`] (N m s^2).
    pub n_rr: T,
}

crate::lane_struct!(VesselCoeffs {
    m11,
    m22,
    m23,
    m32,
    m33,
    i11,
    i22,
    i23,
    i32,
    i33,
    c13v,
    c13r,
    x_u,
    x_uu,
    x_uuu,
    y_v,
    y_vv,
    y_rv,
    y_r,
    y_vr,
    y_rr,
    n_v,
    n_vv,
    n_rv,
    n_r,
    n_vr,
    n_rr
});

impl VesselCoeffs<f64> {
    fn new(p: &VesselParams, m: &Matrix3<f64>, m_inv: &Matrix3<f64>) -> Self {
        VesselCoeffs {
            m11: m[(0, 0)],
            m22: m[(1, 1)],
            m23: m[(1, 2)],
            m32: m[(2, 1)],
            m33: m[(2, 2)],
            i11: m_inv[(0, 0)],
            i22: m_inv[(1, 1)],
            i23: m_inv[(1, 2)],
            i32: m_inv[(2, 1)],
            i33: m_inv[(2, 2)],
            c13v: -p.m - p.y_dv,
            c13r: p.m * p.xg - p.y_dr,
            x_u: p.x_u,
            x_uu: p.x_uu,
            x_uuu: p.x_uuu,
            y_v: p.y_v,
            y_vv: p.y_vv,
            y_rv: p.y_rv,
            y_r: p.y_r,
            y_vr: p.y_vr,
            y_rr: p.y_rr,
            n_v: p.n_v,
            n_vv: p.n_vv,
            n_rv: p.n_rv,
            n_r: p.n_r,
            n_vr: p.n_vr,
            n_rr: p.n_rr,
        }
    }
}

impl VesselCoeffs<f64> {
    /// The Jacobian `dn/dnu` of `n(nu) = C(nu) nu + D(nu) nu` ([`VesselCoeffs::forces`]),
    /// differentiated by hand from the same entries, row `i` = `dn_i/d[u, v, r]`. The absolute
    /// values contribute `d|w|/dw = sign(w)` (0 at `w = 0`, a subgradient: `|r| v` has a kink
    /// there). Used by the linearisation of eqs. (4)-(5) ([`crate::plant::rates_jacobian`]).
    pub fn forces_jacobian(&self, form: CoriolisForm, nu: &Vector3<f64>) -> Matrix3<f64> {
        let (u, v, r) = (nu[0], nu[1], nu[2]);
        let (au, av, ar) = (u.abs(), v.abs(), r.abs());
        let sg = |w: f64| {
            if w > 0.0 {
                1.0
            } else if w < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        let (sv, sr) = (sg(v), sg(r));
        let a = self.m22 * v + self.m23 * r;
        // d(C(nu) nu)/dnu
        let c = match form {
            // C nu = [-a r, m11 u r, a u - m11 u v]
            CoriolisForm::SkewSymmetric => Matrix3::new(
                0.0,
                -self.m22 * r,
                -self.m22 * v - 2.0 * self.m23 * r,
                self.m11 * r,
                0.0,
                self.m11 * u,
                a - self.m11 * v,
                (self.m22 - self.m11) * u,
                self.m23 * u,
            ),
            // C nu = [(c13v v - c13r r) r, m11 u r, a u + m11 u v]
            CoriolisForm::Printed => Matrix3::new(
                0.0,
                self.c13v * r,
                self.c13v * v - 2.0 * self.c13r * r,
                self.m11 * r,
                0.0,
                self.m11 * u,
                a + self.m11 * v,
                (self.m22 + self.m11) * u,
                self.m23 * u,
            ),
        };
        // d(D(nu) nu)/dnu: D nu = [d11 u, d22 v + d23 r, d32 v + d33 r]
        let d11 = -self.x_u - 2.0 * self.x_uu * au - 3.0 * self.x_uuu * u * u;
        let d22 = -self.y_v - 2.0 * self.y_vv * av - self.y_rv * ar - self.y_vr * sv * r;
        let d23 = -self.y_rv * sr * v - self.y_r - self.y_vr * av - 2.0 * self.y_rr * ar;
        let d32 = -self.n_v - 2.0 * self.n_vv * av - self.n_rv * ar - self.n_vr * sv * r;
        let d33 = -self.n_rv * sr * v - self.n_r - self.n_vr * av - 2.0 * self.n_rr * ar;
        c + Matrix3::new(d11, 0.0, 0.0, 0.0, d22, d23, 0.0, d32, d33)
    }
}

impl<T: Real> VesselCoeffs<T> {
    /// `n(nu) = C(nu) nu + D(nu) nu` (g = 0), written out on the sparsity of `C` and `D`.
    #[inline(always)]
    pub fn forces(&self, form: CoriolisForm, nu: V3<T>) -> V3<T> {
        let (u, v, r) = (nu[0], nu[1], nu[2]);
        let a = self.m22 * v + self.m23 * r;
        let c_nu = match form {
            // C = [[0, 0, -a], [0, 0, m11 u], [a, -m11 u, 0]]
            CoriolisForm::SkewSymmetric => V3::new(-a * r, self.m11 * u * r, a * u - self.m11 * u * v),
            CoriolisForm::Printed => {
                let c13 = self.c13v * v - self.c13r * r;
                V3::new(c13 * r, self.m11 * u * r, a * u + self.m11 * u * v)
            }
        };
        // D(nu) as in [`VesselParams::damping`], entry by entry.
        let (au, av, ar) = (u.abs(), v.abs(), r.abs());
        let d11 = -self.x_u - self.x_uu * au - self.x_uuu * u * u;
        let d22 = -self.y_v - self.y_vv * av - self.y_rv * ar;
        let d23 = -self.y_r - self.y_vr * av - self.y_rr * ar;
        let d32 = -self.n_v - self.n_vv * av - self.n_rv * ar;
        let d33 = -self.n_r - self.n_vr * av - self.n_rr * ar;
        c_nu + V3::new(d11 * u, d22 * v + d23 * r, d32 * v + d33 * r)
    }

    /// `M v` (surge decoupled from the sway-yaw block).
    #[inline(always)]
    pub fn mul_mass(&self, v: V3<T>) -> V3<T> {
        V3::new(
            self.m11 * v[0],
            self.m22 * v[1] + self.m23 * v[2],
            self.m32 * v[1] + self.m33 * v[2],
        )
    }

    /// `M^-1 v` (same sparsity as `M`).
    #[inline(always)]
    pub fn mul_mass_inv(&self, v: V3<T>) -> V3<T> {
        V3::new(
            self.i11 * v[0],
            self.i22 * v[1] + self.i23 * v[2],
            self.i32 * v[1] + self.i33 * v[2],
        )
    }

    /// Eq. (5): `nu' = M^-1 (tau + H - n)`, `n = C(nu) nu + D(nu) nu`.
    #[inline(always)]
    pub fn acceleration_with_forces(&self, n: V3<T>, tau: V3<T>, h: V3<T>) -> V3<T> {
        self.mul_mass_inv(tau + h - n)
    }
}
