//! The target: a point that moves along a path at a speed of its own, with
//! heading equal to the path's tangent (section 2 of the paper).
//!
//! The paper's path is `y = 4 sin(x)/(0.95 x)` for x in (0, 5π]; at x = 0
//! it takes its limit 4/0.95. Any `y = f(x)` can be given as a function; the
//! target then moves along the graph at constant arc-length speed.

use std::fmt;
use std::sync::Arc;

use crate::geometry::{wrap_angle, Vec2};
use crate::robot::Pose;

/// A scalar function of x, for graph paths `y = f(x)`.
pub type GraphFn = Arc<dyn Fn(f64) -> f64 + Send + Sync>;

/// The paper's target path, `y = 4 sin(x) / (0.95 x)`, with its limit at 0.
pub fn paper_path_y(x: f64) -> f64 {
    const K: f64 = 4.0 / 0.95;
    if x.abs() < 1e-4 {
        // sin(x)/x = 1 − x²/6 + O(x⁴)
        K * (1.0 - x * x / 6.0)
    } else {
        K * x.sin() / x
    }
}

/// A path the target moves along.
#[derive(Clone)]
pub enum Path {
    /// Stays at one point, facing `heading` (rad).
    Fixed { point: Vec2, heading: f64 },
    /// From `from` to `to`, then stops.
    Line { from: Vec2, to: Vec2 },
    /// Circle around `center`, starting at angle `start` (rad),
    /// counter-clockwise when `ccw`. Never ends.
    Circle {
        center: Vec2,
        radius: f64,
        start: f64,
        ccw: bool,
    },
    /// Through the waypoints in order, then stops (or starts again when
    /// `looped`).
    Polyline { points: Vec<Vec2>, looped: bool },
    /// The graph `y = f(x)` from `x0` to `x1` (either direction).
    Graph {
        f: GraphFn,
        x0: f64,
        x1: f64,
        label: String,
    },
}

impl fmt::Debug for Path {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Path::Fixed { point, heading } => write!(f, "Fixed({point:?}, {heading})"),
            Path::Line { from, to } => write!(f, "Line({from:?} -> {to:?})"),
            Path::Circle { center, radius, .. } => write!(f, "Circle({center:?}, r={radius})"),
            Path::Polyline { points, looped } => {
                write!(f, "Polyline({} points, looped={looped})", points.len())
            }
            Path::Graph { label, x0, x1, .. } => write!(f, "Graph(y = {label}, x in [{x0}, {x1}])"),
        }
    }
}

impl Path {
    /// The paper's path, `y = 4 sin(x)/(0.95 x)`, from `x0` to `x1`.
    pub fn paper(x0: f64, x1: f64) -> Path {
        Path::Graph {
            f: Arc::new(paper_path_y),
            x0,
            x1,
            label: "4*sin(x)/(0.95*x)".into(),
        }
    }

    /// The starting parameter (arc length, angle or x).
    fn start_param(&self) -> f64 {
        match self {
            Path::Graph { x0, .. } => *x0,
            Path::Circle { start, .. } => *start,
            _ => 0.0,
        }
    }

    /// Position, tangent heading (rad) and curvature (1/m) at parameter `u`.
    fn sample(&self, u: f64) -> (Vec2, f64, f64) {
        match self {
            Path::Fixed { point, heading } => (*point, *heading, 0.0),
            Path::Line { from, to } => {
                let d = *to - *from;
                let l = d.length();
                let t = if l > 0.0 { (u / l).min(1.0) } else { 0.0 };
                (from.lerp(*to, t), d.angle(), 0.0)
            }
            Path::Circle {
                center,
                radius,
                ccw,
                ..
            } => {
                let p = *center + Vec2::from_polar(u, *radius);
                let sign = if *ccw { 1.0 } else { -1.0 };
                (
                    p,
                    wrap_angle(u + sign * std::f64::consts::FRAC_PI_2),
                    sign / radius,
                )
            }
            Path::Polyline { points, .. } => polyline_sample(points, u),
            Path::Graph { f, x0, x1, .. } => {
                let dir = if x1 >= x0 { 1.0 } else { -1.0 };
                let (y, d1, d2) = derivatives(f, u);
                let heading = Vec2::new(dir, dir * d1).angle();
                let kappa = d2 / (1.0 + d1 * d1).powf(1.5);
                (Vec2::new(u, y), heading, kappa)
            }
        }
    }

    /// The parameter after moving `ds` m along the path from `u`, and
    /// whether the path has ended there.
    fn advance(&self, u: f64, ds: f64) -> (f64, bool) {
        match self {
            Path::Fixed { .. } => (u, true),
            Path::Line { from, to } => {
                let l = from.distance(*to);
                ((u + ds).min(l), u + ds >= l)
            }
            Path::Circle { radius, ccw, .. } => {
                let sign = if *ccw { 1.0 } else { -1.0 };
                (u + sign * ds / radius, false)
            }
            Path::Polyline { points, looped } => {
                let total = polyline_length(points, *looped);
                let next = u + ds;
                if *looped && total > 0.0 {
                    (next.rem_euclid(total), false)
                } else {
                    (next.min(total), next >= total)
                }
            }
            Path::Graph { f, x0, x1, .. } => graph_advance(f, u, ds, *x0, *x1),
        }
    }
}

/// The step of the central differences at `x`.
fn diff_step(x: f64) -> f64 {
    1e-4 * (1.0 + x.abs())
}

/// f′ by the central difference of `fm` = f(x − h) and `fp` = f(x + h).
fn slope(fm: f64, fp: f64, h: f64) -> f64 {
    (fp - fm) / (2.0 * h)
}

/// f, f′ and f″ by central differences.
fn derivatives(f: &GraphFn, x: f64) -> (f64, f64, f64) {
    let h = diff_step(x);
    let (fm, f0, fp) = (f(x - h), f(x), f(x + h));
    (f0, slope(fm, fp, h), (fp - 2.0 * f0 + fm) / (h * h))
}

/// dx/ds along the graph, signed toward `x1` (f′ alone: two evaluations
/// of f, not the three of [`derivatives`], the same bits).
fn dx_ds(f: &GraphFn, x: f64, dir: f64) -> f64 {
    let h = diff_step(x);
    let d1 = slope(f(x - h), f(x + h), h);
    dir / (1.0 + d1 * d1).sqrt()
}

/// Moves `ds` m of arc length along `y = f(x)` by four RK4 sub-steps.
fn graph_advance(f: &GraphFn, x: f64, ds: f64, x0: f64, x1: f64) -> (f64, bool) {
    let dir = if x1 >= x0 { 1.0 } else { -1.0 };
    let n = 4;
    let h = ds / n as f64;
    let mut x = x;
    for _ in 0..n {
        let k1 = dx_ds(f, x, dir);
        let k2 = dx_ds(f, x + 0.5 * h * k1, dir);
        let k3 = dx_ds(f, x + 0.5 * h * k2, dir);
        let k4 = dx_ds(f, x + h * k3, dir);
        x += h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
    }
    let done = (x - x1) * dir >= 0.0;
    (if done { x1 } else { x }, done)
}

fn polyline_length(points: &[Vec2], looped: bool) -> f64 {
    let open: f64 = points.windows(2).map(|w| w[0].distance(w[1])).sum();
    match (looped, points.first(), points.last()) {
        (true, Some(a), Some(b)) => open + a.distance(*b),
        _ => open,
    }
}

fn polyline_sample(points: &[Vec2], u: f64) -> (Vec2, f64, f64) {
    let mut left = u;
    let n = points.len();
    for i in 0..n {
        let a = points[i];
        let b = points[(i + 1) % n];
        let l = a.distance(b);
        if (left <= l && l > 0.0) || i + 2 == n {
            let t = if l > 0.0 {
                (left / l).clamp(0.0, 1.0)
            } else {
                0.0
            };
            return (a.lerp(b, t), (b - a).angle(), 0.0);
        }
        left -= l;
    }
    (points[0], 0.0, 0.0)
}

/// A target moving along its path.
#[derive(Clone, Debug)]
pub struct Target {
    pub path: Path,
    /// Speed along the path, m/s.
    pub speed: f64,
    /// Time before the target starts moving, s.
    pub start_delay: f64,
    u: f64,
    finished: bool,
    /// Time since the start, s.
    t: f64,
}

/// What a leader's tracking law needs of the target: its pose and its
/// velocities (the reference `v_r`, `ω_r` of eq 5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetState {
    pub pose: Pose,
    /// m/s
    pub v: f64,
    /// rad/s
    pub omega: f64,
}

impl Target {
    pub fn new(path: Path, speed: f64, start_delay: f64) -> Target {
        let u = path.start_param();
        let finished = matches!(path, Path::Fixed { .. });
        Target {
            path,
            speed,
            start_delay,
            u,
            finished,
            t: 0.0,
        }
    }

    fn moving(&self) -> bool {
        !self.finished && self.t >= self.start_delay && self.speed > 0.0
    }

    pub fn state(&self) -> TargetState {
        let (p, heading, kappa) = self.path.sample(self.u);
        let v = if self.moving() { self.speed } else { 0.0 };
        TargetState {
            pose: Pose::new(p.x, p.y, heading),
            v,
            omega: kappa * v,
        }
    }

    /// Whether the target has come to the end of its path.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Moves the target on by `dt` s.
    pub fn advance(&mut self, dt: f64) {
        if self.moving() {
            let (u, done) = self.path.advance(self.u, self.speed * dt);
            self.u = u;
            self.finished = done;
        }
        self.t += dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_path_has_its_limit_at_zero() {
        assert!((paper_path_y(0.0) - 4.0 / 0.95).abs() < 1e-15);
        assert!((paper_path_y(1e-5) - 4.0 / 0.95).abs() < 1e-9);
        let x = 2.0;
        assert!((paper_path_y(x) - 4.0 * x.sin() / (0.95 * x)).abs() < 1e-15);
        assert!(paper_path_y(std::f64::consts::PI).abs() < 1e-15);
    }

    #[test]
    fn graph_target_moves_at_arc_length_speed() {
        let mut t = Target::new(Path::paper(0.0, 5.0 * std::f64::consts::PI), 0.5, 0.0);
        let mut prev = t.state().pose.pos;
        let mut travelled = 0.0;
        for _ in 0..200 {
            t.advance(0.05);
            let p = t.state().pose.pos;
            travelled += p.distance(prev);
            prev = p;
        }
        assert!((travelled - 5.0).abs() < 1e-3, "{travelled}");
        let s = t.state();
        let (_, d1, _) = derivatives(&(Arc::new(paper_path_y) as GraphFn), s.pose.pos.x);
        assert!((s.pose.theta - d1.atan()).abs() < 1e-9);
        assert!((s.pose.pos.y - paper_path_y(s.pose.pos.x)).abs() < 1e-12);
    }

    #[test]
    fn line_target_stops_at_its_end() {
        let mut t = Target::new(
            Path::Line {
                from: Vec2::ZERO,
                to: Vec2::new(3.0, 4.0),
            },
            1.0,
            0.0,
        );
        for _ in 0..70 {
            t.advance(0.1);
        }
        assert!(t.finished());
        assert_eq!(t.state().pose.pos, Vec2::new(3.0, 4.0));
        assert_eq!(t.state().v, 0.0);
    }

    #[test]
    fn circle_target_turns_at_v_over_r() {
        let mut t = Target::new(
            Path::Circle {
                center: Vec2::ZERO,
                radius: 2.0,
                start: 0.0,
                ccw: true,
            },
            1.0,
            0.0,
        );
        t.advance(0.1);
        let s = t.state();
        assert!((s.omega - 0.5).abs() < 1e-12);
        assert!((s.pose.pos.length() - 2.0).abs() < 1e-12);
        assert!((s.pose.theta - (0.05 + std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
    }

    #[test]
    fn polyline_follows_its_legs() {
        let mut t = Target::new(
            Path::Polyline {
                points: vec![Vec2::ZERO, Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0)],
                looped: false,
            },
            1.0,
            0.0,
        );
        t.advance(1.5);
        let s = t.state();
        assert!((s.pose.pos.distance(Vec2::new(1.0, 0.5))) < 1e-12);
        assert!((s.pose.theta - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        t.advance(1.0);
        assert!(t.finished());
    }
}
