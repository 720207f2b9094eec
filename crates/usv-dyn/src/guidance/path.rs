//! A polyline path through waypoints `p_0, ..., p_{n-1}` (earth frame, m), parametrised by arc
//! length `s`, with the path-fixed frame of each segment.
//!
//! Segment `k` runs from `p_k` to `p_{k+1}`; its path angle is `gamma_k = atan2(dy, dx)`, its unit
//! tangent `t_k = [cos gamma_k, sin gamma_k]` and its left normal `n_k = [-sin gamma_k, cos gamma_k]`.
//! A point `p` has, relative to segment `k` (as in Fossen 2021, ch. 12, in this crate's axes):
//!
//! ```text
//! along-track  s_e = t_k . (p - p_k)       (distance travelled along the segment)
//! cross-track  e   = n_k . (p - p_k)       (> 0 on the side n_k points to)
//! ```
//!
//! In the paper's NED frame (`x` north, `y` east, `psi` clockwise from north) `n_k` is the leg's
//! direction turned by +90 deg, i.e. to starboard: `e > 0` means the vessel is right of the leg,
//! looking along it (Fossen's sign).

use crate::error::{Result, UsvError};

/// Most waypoints a path may have (memory is `O(n)`, a step is `O(log n)`).
pub const MAX_WAYPOINTS: usize = 100_000;
/// Largest `|coordinate|` of a waypoint (m): far beyond any survey, small enough that every
/// product formed from it stays finite.
pub const MAX_COORDINATE: f64 = 1.0e9;

/// A validated polyline: at least two points, all finite, no two consecutive points equal.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<[f64; 2]>,
    /// Arc length at each waypoint: `c_0 = 0`, `c_{k+1} = c_k + |p_{k+1} - p_k|`.
    arc: Vec<f64>,
    /// Per segment: `[cos gamma_k, sin gamma_k]`.
    tangent: Vec<[f64; 2]>,
    /// Per segment: `gamma_k`.
    angle: Vec<f64>,
}

impl Path {
    /// Validate `points`; errors name `{field}[i]` (or `{field}[i][j]`).
    pub fn new(field: &str, points: &[[f64; 2]]) -> Result<Self> {
        let n = points.len();
        if n < 2 {
            return Err(UsvError::invalid(
                field,
                format!("{n} point(s)"),
                "needs at least two waypoints",
            ));
        }
        if n > MAX_WAYPOINTS {
            return Err(UsvError::invalid(
                field,
                format!("{n} points"),
                format!("at most {MAX_WAYPOINTS} waypoints"),
            ));
        }
        for (i, p) in points.iter().enumerate() {
            for (j, &c) in p.iter().enumerate() {
                if !c.is_finite() {
                    return Err(UsvError::invalid(
                        format!("{field}[{i}][{j}]"),
                        c,
                        "must be a finite number",
                    ));
                }
                if c.abs() > MAX_COORDINATE {
                    return Err(UsvError::invalid(
                        format!("{field}[{i}][{j}]"),
                        c,
                        format!("|coordinate| must not exceed {MAX_COORDINATE:e} m"),
                    ));
                }
            }
        }
        let mut arc = Vec::with_capacity(n);
        let mut tangent = Vec::with_capacity(n - 1);
        let mut angle = Vec::with_capacity(n - 1);
        arc.push(0.0);
        for k in 0..n - 1 {
            let (dx, dy) = (points[k + 1][0] - points[k][0], points[k + 1][1] - points[k][1]);
            let len = dx.hypot(dy);
            if len == 0.0 {
                return Err(UsvError::invalid(
                    format!("{field}[{}]", k + 1),
                    format!("[{}, {}]", points[k + 1][0], points[k + 1][1]),
                    format!("repeats waypoint {k} (consecutive waypoints must differ)"),
                ));
            }
            arc.push(arc[k] + len);
            tangent.push([dx / len, dy / len]);
            angle.push(dy.atan2(dx));
        }
        Ok(Path {
            points: points.to_vec(),
            arc,
            tangent,
            angle,
        })
    }

    /// The waypoints.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Number of segments, `n - 1`.
    pub fn segments(&self) -> usize {
        self.points.len() - 1
    }

    /// Total length `c_{n-1}` (m).
    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// Arc length at waypoint `i`.
    pub fn arc_at(&self, i: usize) -> f64 {
        self.arc[i]
    }

    /// Length of segment `k`.
    pub fn segment_length(&self, k: usize) -> f64 {
        self.arc[k + 1] - self.arc[k]
    }

    /// Path angle `gamma_k` of segment `k`.
    pub fn angle(&self, k: usize) -> f64 {
        self.angle[k]
    }

    /// `(s_e, e)`: along-track and cross-track coordinates of `p` relative to segment `k`.
    #[inline]
    pub fn frame(&self, k: usize, p: [f64; 2]) -> (f64, f64) {
        let [c, s] = self.tangent[k];
        let (dx, dy) = (p[0] - self.points[k][0], p[1] - self.points[k][1]);
        (c * dx + s * dy, -s * dx + c * dy)
    }

    /// The segment that contains arc length `s` (clamped to the path).
    #[inline]
    pub fn segment_at(&self, s: f64) -> usize {
        // First waypoint with arc > s, minus one; `partition_point` is a binary search.
        let i = self.arc.partition_point(|&c| c <= s);
        i.clamp(1, self.segments()) - 1
    }

    /// The point at arc length `s`, clamped to `[0, length]`.
    #[inline]
    pub fn point_at(&self, s: f64) -> [f64; 2] {
        let s = s.clamp(0.0, self.length());
        let k = self.segment_at(s);
        let d = s - self.arc[k];
        let [c, sn] = self.tangent[k];
        [self.points[k][0] + d * c, self.points[k][1] + d * sn]
    }
}
