//! An extended Kalman filter over a robot's pose (x, y, θ): predicted
//! from its wheel odometry, updated from what it measures (Thrun, Burgard
//! and Fox, *Probabilistic Robotics*, 3.3 and 7.4).
//!
//! - **Predict** from one step's encoder readings: the midpoint arc of
//!   [`super::odometry::advance`], its Jacobians in the state (`F`) and in
//!   the two wheels' readings (`G`), the readings' variance `Q` from
//!   [`Encoders::variance`]: `P ← F P Fᵀ + G Q Gᵀ`.
//! - **Range and bearing** to a point whose position is known to within
//!   a covariance (a beacon: exactly; the leader: its broadcast estimate):
//!   the point's uncertainty is added to the measurement's
//!   (`R + H_L P_L H_Lᵀ`).
//! - **Position fix** (GPS-like): `H = [I 0]`.
//!
//! The update is `K = P Hᵀ S⁻¹`, `P ← P − K S Kᵀ` (symmetrised).
//!
//! An update from a neighbour's estimate is correlated with the robot's
//! own (the follower has fused that leader's estimate before), so it is
//! fused by covariance intersection (Julier and Uhlmann 1997): the prior
//! and the measurement's covariance scaled by `1/ω` and `1/(1−ω)`, `ω`
//! chosen of a few to make the posterior smallest. That is consistent
//! whatever the correlation; beacons and fixes, whose errors are
//! independent, use the plain update.

use crate::geometry::{sin_cos, wrap_angle, Vec2};
use crate::robot::Pose;

use super::odometry::{Encoders, Ticks};

/// The weights covariance intersection chooses among.
const CI_WEIGHTS: [f64; 5] = [0.1, 0.3, 0.5, 0.7, 0.9];

/// A 3 x 3 matrix, row by row.
pub type M3 = [[f64; 3]; 3];

/// A pose estimate and its covariance (x, y in m, θ in rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub pose: Pose,
    pub cov: M3,
}

/// A measurement's model at the estimate: its predicted value, its
/// Jacobian in the state, its covariance, and which components are
/// angles (their innovation wrapped).
struct Model {
    predicted: [f64; 2],
    h: [[f64; 3]; 2],
    r: [[f64; 2]; 2],
    angle: [bool; 2],
}

impl Estimate {
    /// An estimate at `pose` with standard deviations `sd_pos` m (each
    /// axis) and `sd_theta` rad.
    pub fn new(pose: Pose, sd_pos: f64, sd_theta: f64) -> Estimate {
        let mut cov = [[0.0; 3]; 3];
        cov[0][0] = sd_pos * sd_pos;
        cov[1][1] = sd_pos * sd_pos;
        cov[2][2] = sd_theta * sd_theta;
        Estimate { pose, cov }
    }

    /// The standard deviations of x, y and θ.
    pub fn sd(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| self.cov[k][k].max(0.0).sqrt())
    }

    /// The position's standard deviation along its worst axis (the root
    /// of its covariance's larger eigenvalue), m.
    pub fn worst_sd(&self) -> f64 {
        let [[a, b], [_, c]] = self.pos_cov();
        let mid = 0.5 * (a + c);
        (mid + (0.25 * (a - c) * (a - c) + b * b).sqrt())
            .max(0.0)
            .sqrt()
    }

    /// The position's covariance.
    pub fn pos_cov(&self) -> [[f64; 2]; 2] {
        [
            [self.cov[0][0], self.cov[0][1]],
            [self.cov[1][0], self.cov[1][1]],
        ]
    }

    /// Predict: the robot's encoders read `t` over the step.
    pub fn predict(&mut self, enc: &Encoders, t: Ticks) {
        let (ds, dth) = enc.motion(t);
        let mid = self.pose.theta + 0.5 * dth;
        let (s, c) = sin_cos(mid);
        let half = 0.5 / enc.track_m;
        // F = I + u e₃ᵀ with u = (−ds sin, ds cos, 0): F P Fᵀ = P + u P₃ᵀ
        // + P₃ uᵀ + P₃₃ u uᵀ (P₃ the third column).
        let u = [-ds * s, ds * c, 0.0];
        // d(x, y, θ) / d(right, left).
        let g = [
            [0.5 * c - ds * s * half, 0.5 * c + ds * s * half],
            [0.5 * s + ds * c * half, 0.5 * s - ds * c * half],
            [1.0 / enc.track_m, -1.0 / enc.track_m],
        ];
        let (vr, vl) = enc.variance(t);
        // The upper triangle (P symmetric, u₃ = 0), then mirrored.
        let q = &self.cov;
        let mut p = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in i..3 {
                let fpf = q[i][j] + u[i] * q[2][j] + q[i][2] * u[j] + q[2][2] * u[i] * u[j];
                let gqg = g[i][0] * vr * g[j][0] + g[i][1] * vl * g[j][1];
                p[i][j] = fpf + gqg;
                p[j][i] = p[i][j];
            }
        }
        self.cov = p;
        // The arc of `odometry::advance`, its midpoint's sine and cosine
        // already at hand.
        self.pose = Pose::new(
            self.pose.pos.x + ds * c,
            self.pose.pos.y + ds * s,
            wrap_angle(self.pose.theta + dth),
        );
    }

    /// Update from a range `range` m and bearing `bearing` rad (from the
    /// robot's heading) to a point believed at `at` within covariance
    /// `at_cov`, the measurement's standard deviations `sd_range` m and
    /// `sd_bearing` rad; `correlated`: fused by covariance intersection.
    #[allow(clippy::too_many_arguments)]
    pub fn update_range_bearing(
        &mut self,
        at: Vec2,
        at_cov: [[f64; 2]; 2],
        range: f64,
        bearing: f64,
        sd_range: f64,
        sd_bearing: f64,
        correlated: bool,
    ) {
        // The second order for a point known exactly (a beacon); the
        // leader's spread is mostly its own error, which a follower
        // anchored to it shares: counted again there, it costs the
        // followers accuracy (robustness.md: position RMS 0.44 m to 1.4
        // m in the gap worlds with beacons) and earns no consistency.
        let spread = if correlated {
            None
        } else {
            Some(self.pos_cov())
        };
        let model =
            |about: Pose| range_bearing_model(about, spread, at, at_cov, sd_range, sd_bearing);
        let m = model(self.pose);
        let z = [range, bearing];
        let (sp, sr) = if correlated {
            let w = self.ci_weight(&m);
            (1.0 / w, 1.0 / (1.0 - w))
        } else {
            (1.0, 1.0)
        };
        let first = self.updated(&m, z, sp, sr, None);
        if linear_enough(self.pose, first.pose, m.predicted[0]) {
            *self = first;
            return;
        }
        *self = self.iterated(first, model, z, (sp, sr));
    }

    /// The iterated EKF's update (Bell and Cathey 1993: Gauss-Newton on
    /// the prior and the measurement), for a step too long for the model
    /// linearised at the prior (a robot that has dead-reckoned far and
    /// sees a beacon again): the model linearised afresh about each
    /// iterate until the iterate stops moving, the covariance from the
    /// last. Linearised only at the prior, a long step leaves a
    /// covariance that the measurement never earned (the direction round
    /// the beacon, which one range and bearing cannot see, shrunk as if
    /// it could): the filter grows sure of a wrong pose.
    fn iterated(
        &self,
        first: Estimate,
        model: impl Fn(Pose) -> Model,
        z: [f64; 2],
        (sp, sr): (f64, f64),
    ) -> Estimate {
        let mut post = first;
        for _ in 0..IEKF_ITERATIONS {
            let about = post.pose;
            let off = [
                self.pose.pos.x - about.pos.x,
                self.pose.pos.y - about.pos.y,
                wrap_angle(self.pose.theta - about.theta),
            ];
            let next = self.updated(&model(about), z, sp, sr, Some(off));
            let moved = (next.pose.pos - about.pos).length()
                + wrap_angle(next.pose.theta - about.theta).abs();
            post = next;
            if moved < 1e-6 {
                break;
            }
        }
        post
    }

    /// Update from a position fix `z` of standard deviation `sd` m each axis.
    pub fn update_position(&mut self, z: Vec2, sd: f64) {
        let m = Model {
            predicted: [self.pose.pos.x, self.pose.pos.y],
            h: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            r: [[sd * sd, 0.0], [0.0, sd * sd]],
            angle: [false, false],
        };
        *self = self.updated(&m, [z.x, z.y], 1.0, 1.0, None);
    }

    /// Covariance intersection's weight: of ω in {0.1, 0.3, 0.5, 0.7,
    /// 0.9} (any ω in (0, 1) is consistent; the best of these is within a
    /// few per cent of the best of all), the one whose update's
    /// posterior covariance has the least trace. The trace of each is
    /// `tr(P)/ω − tr(P Hᵀ S⁻¹ H P)/ω²` with `S = H P Hᵀ/ω + R/(1−ω)`, a
    /// 2 x 2 inverse a weight; only the chosen one is carried out (the
    /// prior's covariance scaled by `1/ω`, the measurement's by `1/(1−ω)`).
    fn ci_weight(&self, m: &Model) -> f64 {
        let p = &self.cov;
        let mut pht = [[0.0; 2]; 3];
        for (i, row) in pht.iter_mut().enumerate() {
            for (a, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|j| p[i][j] * m.h[a][j]).sum();
            }
        }
        let mut hph = [[0.0; 2]; 2];
        for (a, row) in hph.iter_mut().enumerate() {
            for (b, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|i| m.h[a][i] * pht[i][b]).sum();
            }
        }
        // G = (P Hᵀ)ᵀ (P Hᵀ): tr(P Hᵀ S⁻¹ H P) = Σ S⁻¹_ab G_ba.
        let mut g = [[0.0; 2]; 2];
        for (a, row) in g.iter_mut().enumerate() {
            for (b, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|i| pht[i][a] * pht[i][b]).sum();
            }
        }
        let tr = trace(p);
        let posterior_trace = |w: f64| {
            let (iw, iv) = (1.0 / w, 1.0 / (1.0 - w));
            let mut s = [[0.0; 2]; 2];
            for a in 0..2 {
                for b in 0..2 {
                    s[a][b] = hph[a][b] * iw + m.r[a][b] * iv;
                }
            }
            let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
            if !(det.is_finite() && det.abs() > 1e-18) {
                return f64::INFINITY;
            }
            let si = [[s[1][1], -s[0][1]], [-s[1][0], s[0][0]]];
            let k: f64 = (0..2)
                .map(|a| (0..2).map(|b| si[a][b] * g[b][a]).sum::<f64>())
                .sum::<f64>()
                / det;
            (tr - k * iw) * iw
        };
        // Each weight's trace once; the first of the least.
        let mut w = 0.1;
        let mut least = f64::INFINITY;
        for x in CI_WEIGHTS {
            let t = posterior_trace(x);
            if t < least {
                (least, w) = (t, x);
            }
        }
        w
    }

    /// The EKF update with the prior's covariance scaled by `sp` and the
    /// measurement's by `sr` (1 and 1: the plain update); `m` linearised
    /// at the prior, or about another pose that the prior is `off` from
    /// (the iterated update's innovation `z − h(x̂ᵢ) − H (x̂ − x̂ᵢ)`).
    fn updated(&self, m: &Model, z: [f64; 2], sp: f64, sr: f64, off: Option<[f64; 3]>) -> Estimate {
        let mut p = self.cov;
        for row in &mut p {
            for x in row {
                *x *= sp;
            }
        }
        let mut r = m.r;
        for row in &mut r {
            for x in row {
                *x *= sr;
            }
        }
        // S = H P Hᵀ + R, K = P Hᵀ S⁻¹.
        let mut pht = [[0.0; 2]; 3];
        for (i, row) in pht.iter_mut().enumerate() {
            for (a, x) in row.iter_mut().enumerate() {
                *x = (0..3).map(|j| p[i][j] * m.h[a][j]).sum();
            }
        }
        let mut s = r;
        for (a, row) in s.iter_mut().enumerate() {
            for (b, x) in row.iter_mut().enumerate() {
                *x += (0..3).map(|i| m.h[a][i] * pht[i][b]).sum::<f64>();
            }
        }
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        if det.abs() < 1e-18 || !det.is_finite() {
            return *self;
        }
        let si = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        let mut k = [[0.0; 2]; 3];
        for (row, ph) in k.iter_mut().zip(&pht) {
            for (b, x) in row.iter_mut().enumerate() {
                *x = ph[0] * si[0][b] + ph[1] * si[1][b];
            }
        }
        let mut nu = [0.0; 2];
        for a in 0..2 {
            nu[a] = z[a] - m.predicted[a];
            if let Some(o) = off {
                nu[a] -= m.h[a][0] * o[0] + m.h[a][1] * o[1] + m.h[a][2] * o[2];
            }
            if m.angle[a] {
                nu[a] = wrap_angle(nu[a]);
            }
        }
        let mut dx = [0.0; 3];
        for (x, row) in dx.iter_mut().zip(&k) {
            *x = row[0] * nu[0] + row[1] * nu[1];
        }
        // P − K S Kᵀ = P − K (P Hᵀ)ᵀ, made symmetric.
        let mut cov = p;
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x -= k[i][0] * pht[j][0] + k[i][1] * pht[j][1];
            }
        }
        for (i, j) in [(1, 0), (2, 0), (2, 1)] {
            let m = 0.5 * (cov[i][j] + cov[j][i]);
            (cov[i][j], cov[j][i]) = (m, m);
        }
        Estimate {
            pose: Pose::new(
                self.pose.pos.x + dx[0],
                self.pose.pos.y + dx[1],
                wrap_angle(self.pose.theta + dx[2]),
            ),
            cov,
        }
    }

    /// The normalised estimation error squared against the `truth`:
    /// `eᵀ P⁻¹ e` (chi-square with 3 degrees of freedom for a consistent
    /// filter); infinite where the covariance is singular.
    pub fn nees(&self, truth: Pose) -> f64 {
        let e = [
            self.pose.pos.x - truth.pos.x,
            self.pose.pos.y - truth.pos.y,
            wrap_angle(self.pose.theta - truth.theta),
        ];
        // eᵀ adj(P) e / det(P) for the symmetric P: one division.
        let a = &self.cov;
        let c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1];
        let c11 = a[0][0] * a[2][2] - a[0][2] * a[2][0];
        let c22 = a[0][0] * a[1][1] - a[0][1] * a[1][0];
        let c01 = a[0][2] * a[2][1] - a[0][1] * a[2][2];
        let c02 = a[0][1] * a[1][2] - a[0][2] * a[1][1];
        let c12 = a[0][2] * a[1][0] - a[0][0] * a[1][2];
        let det = a[0][0] * c00 + a[1][0] * c01 + a[2][0] * c02;
        if det.abs() < 1e-30 || !det.is_finite() {
            return f64::INFINITY;
        }
        let q = e[0] * e[0] * c00
            + e[1] * e[1] * c11
            + e[2] * e[2] * c22
            + 2.0 * (e[0] * e[1] * c01 + e[0] * e[2] * c02 + e[1] * e[2] * c12);
        q / det
    }
}

/// The most Gauss-Newton steps of the iterated update.
const IEKF_ITERATIONS: usize = 8;

/// Whether an update's step from `prior` to `post`, for a point at
/// `range` m, is short enough for the model linearised at the prior: the
/// position moved by at most 5 % of the range and the heading by at most
/// 0.05 rad (a bearing's second-order term is then below a few tenths of
/// a per cent of the step).
fn linear_enough(prior: Pose, post: Pose, range: f64) -> bool {
    (post.pos - prior.pos).length() <= 0.05 * range
        && wrap_angle(post.theta - prior.theta).abs() <= 0.05
}

/// Range and bearing from a robot at `about` to a point believed at `at`
/// within `at_cov`: the predicted value, the Jacobian in the robot's
/// state, and the measurement's covariance with the point's uncertainty
/// added through the Jacobian in the point's position.
///
/// With `spread`, the robot's position covariance, to second order (the
/// Gaussian second-order filter: Athans, Wishner and Bertolini 1968;
/// Bar-Shalom, Li and Kirubarajan 2001, 10.3): with `Hₐ` each
/// component's Hessian in the offset, the covariance gains
/// `½ tr(Hₐ D H_b D)` for the offset's spread `D`. Negligible for a robot
/// that knows where it is (centimetres at metres); for one that has
/// dead-reckoned metres off and sees a beacon again, it is the range's
/// curvature across that spread, which a first-order update ignores: it
/// takes the tangent for the circle round the beacon and grows sure of a
/// pose metres off it. (The prediction's own second-order term, `½
/// tr(Hₐ D)`, is left out: where the spread rivals the range it is no
/// longer small and threw estimates kilometres off.)
fn range_bearing_model(
    about: Pose,
    spread: Option<[[f64; 2]; 2]>,
    at: Vec2,
    at_cov: [[f64; 2]; 2],
    sd_range: f64,
    sd_bearing: f64,
) -> Model {
    let d = at - about.pos;
    let q = d.dot(d).max(1e-12);
    let r = q.sqrt();
    // In the robot's state, and in the point's position.
    let h = [[-d.x / r, -d.y / r, 0.0], [d.y / q, -d.x / q, -1.0]];
    let hl = [[d.x / r, d.y / r], [-d.y / q, d.x / q]];
    let mut rm = [[sd_range * sd_range, 0.0], [0.0, sd_bearing * sd_bearing]];
    for a in 0..2 {
        for b in 0..2 {
            for i in 0..2 {
                for j in 0..2 {
                    rm[a][b] += hl[a][i] * at_cov[i][j] * hl[b][j];
                }
            }
        }
    }
    let predicted = [r, wrap_angle(d.y.atan2(d.x) - about.theta)];
    if let Some(p) = spread {
        // The Hessians in the offset: the range's (I − u uᵀ)/r, the
        // bearing's.
        let (u, v) = (d.x / r, d.y / r);
        let (c, s) = (2.0 * d.x * d.y / (q * q), (d.y * d.y - d.x * d.x) / (q * q));
        let hess = [
            [[v * v / r, -u * v / r], [-u * v / r, u * u / r]],
            [[c, s], [s, -c]],
        ];
        let hd = hess.map(|h| mul2(h, add2(p, at_cov)));
        for a in 0..2 {
            for b in 0..2 {
                let m = mul2(hd[a], hd[b]);
                rm[a][b] += 0.5 * (m[0][0] + m[1][1]);
            }
        }
    }
    Model {
        predicted,
        h,
        r: rm,
        angle: [false, true],
    }
}

fn add2(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [a[0][0] + b[0][0], a[0][1] + b[0][1]],
        [a[1][0] + b[1][0], a[1][1] + b[1][1]],
    ]
}

fn mul2(a: [[f64; 2]; 2], b: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    [
        [
            a[0][0] * b[0][0] + a[0][1] * b[1][0],
            a[0][0] * b[0][1] + a[0][1] * b[1][1],
        ],
        [
            a[1][0] * b[0][0] + a[1][1] * b[1][0],
            a[1][0] * b[0][1] + a[1][1] * b[1][1],
        ],
    ]
}

#[cfg(test)]
fn mul(a: &M3, b: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

fn trace(a: &M3) -> f64 {
    a[0][0] + a[1][1] + a[2][2]
}

#[cfg(test)]
fn inverse(a: &M3) -> Option<M3> {
    let c = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        a[r0][c0] * a[r1][c1] - a[r0][c1] * a[r1][c0]
    };
    let det = a[0][0] * c(0, 0) + a[0][1] * c(0, 1) + a[0][2] * c(0, 2);
    if det.abs() < 1e-30 || !det.is_finite() {
        return None;
    }
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = c(j, i) / det;
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localization::odometry::{advance, motion_between};
    use crate::rng::Rng;

    #[test]
    fn the_worst_axis_of_a_tilted_spread() {
        // sd 0.3 m along 30 degrees, 0.1 m across it.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let (a, b) = (0.09, 0.01);
        let mut e = Estimate::new(Pose::new(0.0, 0.0, 0.0), 0.0, 0.1);
        e.cov[0][0] = a * c * c + b * s * s;
        e.cov[1][1] = a * s * s + b * c * c;
        (e.cov[0][1], e.cov[1][0]) = ((a - b) * c * s, (a - b) * c * s);
        assert!((e.worst_sd() - 0.3).abs() < 1e-12, "{}", e.worst_sd());
    }

    fn enc(k: f64) -> Encoders {
        Encoders {
            track_m: 0.16,
            k,
            wheel_radius_error: 0.0,
            track_error: 0.0,
        }
    }

    #[test]
    fn the_inverse_and_the_nees_are_right() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]];
        let ai = inverse(&a).unwrap();
        let id = mul(&a, &ai);
        for (i, row) in id.iter().enumerate() {
            for (j, x) in row.iter().enumerate() {
                assert!((x - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        let e = Estimate::new(Pose::new(1.0, 0.0, 0.0), 0.5, 0.1);
        // One standard deviation off in x: NEES 1.
        assert!((e.nees(Pose::new(0.5, 0.0, 0.0)) - 1.0).abs() < 1e-12);
        // With correlations: eᵀ P⁻¹ e by the inverse.
        let e = Estimate {
            pose: Pose::new(0.3, -0.2, 0.1),
            cov: a,
        };
        let d = [0.3, -0.2, 0.1];
        let want: f64 = (0..3)
            .map(|i| (0..3).map(|j| d[i] * ai[i][j] * d[j]).sum::<f64>())
            .sum();
        assert!((e.nees(Pose::new(0.0, 0.0, 0.0)) - want).abs() < 1e-12);
    }

    #[test]
    fn a_fix_pulls_the_estimate_as_the_kalman_gain_says() {
        let mut e = Estimate::new(Pose::new(0.0, 0.0, 0.0), 1.0, 0.1);
        e.update_position(Vec2::new(2.0, 0.0), 1.0);
        // Equal variances: halfway, the variance halved.
        assert!((e.pose.pos.x - 1.0).abs() < 1e-12);
        assert!((e.cov[0][0] - 0.5).abs() < 1e-12 && (e.cov[2][2] - 0.01).abs() < 1e-12);
    }

    /// Monte-Carlo runs of a robot driving a slow curve for `steps` steps,
    /// filtered with `update` each step: the mean NEES over every run and
    /// step, and the share of position samples within 3 sigma.
    fn monte_carlo(
        runs: usize,
        steps: usize,
        k: f64,
        update: impl Fn(&mut Estimate, Pose, &mut Rng),
    ) -> (f64, f64) {
        let e = enc(k);
        let (mut nees, mut within, mut n) = (0.0, 0usize, 0usize);
        for run in 0..runs {
            let mut g = Rng::stream(99, run as u64);
            let mut truth = Pose::new(0.0, 0.0, 0.0);
            let mut est = Estimate::new(truth, 1e-3, 1e-3);
            for step in 0..steps {
                let next = advance(truth, 0.025, 0.004 * (step as f64 * 0.01).sin());
                let (ds, dth) = motion_between(truth, next);
                est.predict(&e, e.read(ds, dth, g.normal(), g.normal()));
                truth = next;
                update(&mut est, truth, &mut g);
                nees += est.nees(truth);
                let sd = est.sd();
                let dx = est.pose.pos - truth.pos;
                within += usize::from(dx.x.abs() <= 3.0 * sd[0] && dx.y.abs() <= 3.0 * sd[1]);
                n += 1;
            }
        }
        (nees / n as f64, within as f64 / n as f64)
    }

    #[test]
    fn dead_reckoning_is_consistent_and_its_covariance_grows() {
        // Small wheel noise: the heading's spread stays small enough for
        // the linearisation (an EKF's dead reckoning grows overconfident
        // once the heading is unsure by tens of degrees).
        let (nees, within) = monte_carlo(200, 400, 0.003, |_, _, _| {});
        // Mean of 80,000 chi-square(3) samples (runs correlated in time:
        // a loose band round 3).
        assert!((2.5..3.5).contains(&nees), "mean NEES {nees}");
        assert!(within >= 0.95, "{within}");
    }

    #[test]
    fn beacons_and_fixes_keep_the_filter_consistent_and_bounded() {
        let beacons = [
            Vec2::new(5.0, 3.0),
            Vec2::new(0.0, -4.0),
            Vec2::new(9.0, -2.0),
        ];
        let (sr, sb) = (0.03, 0.02);
        let update = |est: &mut Estimate, truth: Pose, g: &mut Rng| {
            for b in beacons {
                let d = b - truth.pos;
                let range = d.length() + sr * g.normal();
                let bearing = wrap_angle(d.y.atan2(d.x) - truth.theta + sb * g.normal());
                est.update_range_bearing(b, [[0.0; 2]; 2], range, bearing, sr, sb, false);
            }
        };
        let (nees, within) = monte_carlo(200, 400, 0.01, update);
        // 200 runs: the 95 % band of the mean of 200 chi-square(3) is
        // about 3 ± 0.34 at each step; over all steps, tighter still.
        assert!((2.66..3.34).contains(&nees), "mean NEES {nees}");
        assert!(within >= 0.95, "{within}");
        let fix = |est: &mut Estimate, truth: Pose, g: &mut Rng| {
            let z = truth.pos + Vec2::new(g.normal(), g.normal()) * 0.2;
            est.update_position(z, 0.2);
        };
        let (nees, within) = monte_carlo(200, 400, 0.01, fix);
        assert!((2.5..3.5).contains(&nees), "fix: mean NEES {nees}");
        assert!(within >= 0.95, "fix: {within}");
    }

    /// A robot lost by a metre and half a radian measures a beacon 4 m
    /// off, scan after scan from where it stands: over many draws of the
    /// truth from its prior and of the measurements, the first update's
    /// NEES averages about 3 (2.4: a little cautious) and the error shrinks. Ten updates from one
    /// place are overconfident still (the direction round the beacon,
    /// which one place cannot see, shrinks as the linearisation moves),
    /// but a tenth as much as to first order (linearised once at the
    /// prior, no second-order term).
    #[test]
    fn a_lost_robot_that_sees_a_beacon_grows_no_surer_than_it_should() {
        let at = Vec2::new(4.0, 0.0);
        let (sr, sb) = (0.02, 1f64.to_radians());
        let mut g = Rng::new(3);
        let trials = 1000;
        let (mut first_nees, mut nees, mut plain_nees) = (0.0, 0.0, 0.0);
        let (mut before, mut after) = (0.0, 0.0);
        for _ in 0..trials {
            let mut prior = Estimate::new(Pose::new(0.0, 0.0, 0.0), 1.0, 0.5);
            prior.cov[0][1] = 0.3;
            prior.cov[1][0] = 0.3;
            // The truth as the prior says it may be (a Cholesky factor).
            let (a, b) = g.normal_pair();
            let pos = Vec2::new(a, 0.3 * a + 0.91f64.sqrt() * b);
            let truth = Pose::new(pos.x, pos.y, 0.5 * g.normal());
            let d = at - truth.pos;
            let (mut est, mut plain) = (prior, prior);
            for scan in 0..10 {
                let (nr, nb) = g.normal_pair();
                let z = [
                    d.length() + sr * nr,
                    wrap_angle(d.y.atan2(d.x) - truth.theta + sb * nb),
                ];
                est.update_range_bearing(at, [[0.0; 2]; 2], z[0], z[1], sr, sb, false);
                let m = range_bearing_model(plain.pose, None, at, [[0.0; 2]; 2], sr, sb);
                plain = plain.updated(&m, z, 1.0, 1.0, None);
                if scan == 0 {
                    first_nees += est.nees(truth).min(1e6);
                    after += (est.pose.pos - pos).dot(est.pose.pos - pos);
                }
            }
            nees += est.nees(truth).min(1e6);
            plain_nees += plain.nees(truth).min(1e6);
            before += pos.dot(pos);
        }
        let n = trials as f64;
        let (first_nees, nees, plain_nees) = (first_nees / n, nees / n, plain_nees / n);
        assert!(
            (2.0..4.0).contains(&first_nees),
            "first update: mean NEES {first_nees}"
        );
        assert!(
            after < 0.6 * before,
            "RMS {} from {}",
            (after / n).sqrt(),
            (before / n).sqrt()
        );
        assert!(
            nees < 0.1 * plain_nees,
            "ten updates: NEES {nees}, first order {plain_nees}"
        );
    }

    #[test]
    fn the_weights_trace_is_the_updates_trace() {
        let mut e = Estimate::new(Pose::new(0.3, -0.2, 0.4), 0.3, 0.05);
        e.cov[0][1] = 0.01;
        e.cov[1][0] = 0.01;
        let at = Vec2::new(1.0, 0.5);
        let mut best = (f64::INFINITY, 0.0);
        let m = |e: &Estimate| {
            let d = at - e.pose.pos;
            let (q, r) = (d.dot(d), d.length());
            Model {
                predicted: [r, wrap_angle(d.y.atan2(d.x) - e.pose.theta)],
                h: [[-d.x / r, -d.y / r, 0.0], [d.y / q, -d.x / q, -1.0]],
                r: [[0.01, 0.0], [0.0, 0.002]],
                angle: [false, true],
            }
        };
        for w in CI_WEIGHTS {
            let t = trace(
                &e.updated(&m(&e), [1.0, 0.1], 1.0 / w, 1.0 / (1.0 - w), None)
                    .cov,
            );
            if t < best.0 {
                best = (t, w);
            }
        }
        let w = e.ci_weight(&m(&e));
        assert_eq!(w, best.1);
        let ci = e.updated(&m(&e), [1.0, 0.1], 1.0 / w, 1.0 / (1.0 - w), None);
        let want = e.updated(&m(&e), [1.0, 0.1], 1.0 / best.1, 1.0 / (1.0 - best.1), None);
        assert!((trace(&ci.cov) - trace(&want.cov)).abs() < 1e-12);
    }

    #[test]
    fn covariance_intersection_never_claims_more_than_either_source() {
        let mut e = Estimate::new(Pose::new(0.0, 0.0, 0.0), 0.3, 0.05);
        let before = e.cov;
        let at = Vec2::new(1.0, 0.0);
        for _ in 0..50 {
            // The same leader estimate, fused again and again: a plain
            // update would shrink the variance toward nothing.
            e.update_range_bearing(at, [[0.04, 0.0], [0.0, 0.04]], 1.0, 0.0, 0.02, 0.01, true);
        }
        assert!(e.cov[0][0] <= before[0][0] + 1e-12);
        assert!(
            e.cov[0][0] > 0.5 * 0.04,
            "x variance {} below the leader's",
            e.cov[0][0]
        );
        let mut plain = Estimate::new(Pose::new(0.0, 0.0, 0.0), 0.3, 0.05);
        for _ in 0..50 {
            plain.update_range_bearing(at, [[0.04, 0.0], [0.0, 0.04]], 1.0, 0.0, 0.02, 0.01, false);
        }
        assert!(
            plain.cov[0][0] < 0.5 * e.cov[0][0],
            "{} {}",
            plain.cov[0][0],
            e.cov[0][0]
        );
    }
}
