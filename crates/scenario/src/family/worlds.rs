//! The worlds of each family kind: obstacles, and where a kind needs it
//! the target and the squad's schedule.
//!
//! Kinds beyond the first four are the classes of worlds users draw that
//! the paper's situation does not cover (issue #15): two gaps in
//! succession (`gaps`), an L-shaped corridor (`bend`), a lone disc a few
//! metres after a gap (`gap_disc`), a funnel whose throat is the passage
//! (`funnel`), a schedule that turns or scales the formation while it
//! crosses (`schedule_gap`), a gap at an angle to the approach
//! (`oblique_gap`), a target faster than the cruise speed that never
//! stops (`chase`), and a cul-de-sac open toward the squad with the
//! target behind its back wall (`dead_end`: no reactive rule gets out of
//! it; a map does).

use formica_core::rng::Rng;

use super::{Draw, Param};

/// Every kind, for messages.
pub(super) const KINDS: [&str; 12] = [
    "gap",
    "field",
    "corridor",
    "open",
    "gaps",
    "bend",
    "gap_disc",
    "funnel",
    "schedule_gap",
    "oblique_gap",
    "chase",
    "dead_end",
];

/// The parameters each kind knows, with their defaults.
pub(super) fn known(kind: &str) -> Option<&'static [(&'static str, &'static str)]> {
    Some(match kind {
        "gap" => &[
            ("gap_width", "{ range = [0.55, 2.5] }"),
            ("obstacle_radius", "1.0"),
            ("robots", "[6]"),
            ("path", "[\"paper\", \"line\"]"),
        ],
        "field" => &[
            ("density", "{ range = [0.02, 0.05] }"),
            ("size", "{ range = [0.3, 0.8] }"),
            ("robots", "[6]"),
            ("path", "[\"line\", \"waypoints\"]"),
        ],
        "corridor" => &[
            ("width", "{ range = [0.6, 1.5] }"),
            ("length", "{ range = [1.0, 4.0] }"),
            ("robots", "[6]"),
            ("path", "[\"line\"]"),
        ],
        "open" => &[
            ("robots", "[3, 6, 10]"),
            ("path", "[\"line\", \"circle\", \"waypoints\", \"paper\"]"),
        ],
        "gaps" => &[
            ("gap_width", "{ range = [0.6, 1.2] }"),
            ("second_width", "{ range = [0.6, 1.2] }"),
            ("spacing", "{ range = [1.5, 4.0] }"),
            ("offset", "{ range = [-0.5, 0.5] }"),
            ("obstacle_radius", "0.8"),
            ("robots", "[6]"),
        ],
        "bend" => &[
            ("width", "{ range = [1.0, 1.6] }"),
            ("leg", "{ range = [3.0, 6.0] }"),
            ("second_leg", "{ range = [3.0, 6.0] }"),
            ("robots", "[6]"),
        ],
        "gap_disc" => &[
            ("gap_width", "{ range = [0.6, 1.2] }"),
            ("after", "{ range = [2.0, 5.0] }"),
            ("disc_radius", "{ range = [0.4, 1.0] }"),
            ("obstacle_radius", "1.0"),
            ("robots", "[6]"),
        ],
        "funnel" => &[
            ("throat", "{ range = [0.6, 1.4] }"),
            ("mouth", "{ range = [4.0, 7.0] }"),
            ("length", "{ range = [2.0, 4.0] }"),
            ("robots", "[6]"),
        ],
        "schedule_gap" => &[
            ("gap_width", "{ range = [0.6, 1.2] }"),
            ("obstacle_radius", "1.0"),
            ("at", "{ range = [8.0, 20.0] }"),
            ("rotation_deg", "{ range = [-60.0, 60.0] }"),
            ("scale", "{ range = [0.7, 1.4] }"),
            ("robots", "[6]"),
        ],
        "oblique_gap" => &[
            ("gap_width", "{ range = [0.7, 1.2] }"),
            ("angle_deg", "{ range = [30.0, 60.0] }"),
            ("obstacle_radius", "1.0"),
            ("robots", "[6]"),
        ],
        "chase" => &[
            ("target_speed", "{ range = [0.55, 0.85] }"),
            ("robots", "[3, 6]"),
            ("path", "[\"line\", \"circle\"]"),
        ],
        "dead_end" => &[
            ("width", "{ range = [2.5, 6.0] }"),
            ("depth", "{ range = [3.0, 7.0] }"),
            ("behind", "{ range = [2.0, 5.0] }"),
            ("offset", "{ range = [-1.0, 1.0] }"),
            ("robots", "[3, 6]"),
        ],
        _ => return None,
    })
}

/// What a kind puts in a scenario besides the squad's robots and spawn.
pub(super) struct World {
    /// `[[obstacles]]` tables.
    pub obstacles: String,
    /// The squad's `target = ...` line, if the kind sets it.
    pub target: Option<String>,
    /// More keys of the squad (a `schedule`), if any.
    pub squad: String,
}

impl World {
    fn obstacles(obstacles: String) -> World {
        World {
            obstacles,
            target: None,
            squad: String::new(),
        }
    }
}

pub(super) fn target_line(path: &str, rng: &mut Rng) -> String {
    match path {
        "paper" => "target = { path = \"paper\", x_range = [0.05, 15.70796], speed = 0.5 }".into(),
        "circle" => "target = { path = \"circle\", center = [8.0, 0.0], radius = 5.0, start_deg = 180.0, clockwise = true, speed = 0.4 }".into(),
        "waypoints" => {
            let mut pts = vec!["[2.0, 0.0]".to_string()];
            for k in 1..4 {
                pts.push(format!("[{:.3}, {:.3}]", 2.0 + 4.0 * k as f64, rng.uniform(-2.5, 2.5)));
            }
            format!("target = {{ path = \"polyline\", points = [{}], speed = 0.4 }}", pts.join(", "))
        }
        _ => "target = { path = \"line\", from = [2.0, 0.0], to = [18.0, 0.0], speed = 0.4 }".into(),
    }
}

fn circle(x: f64, y: f64, r: f64) -> String {
    format!("[[obstacles]]\nkind = \"circle\"\ncenter = [{x:.4}, {y:.4}]\nradius = {r:.4}\n")
}

fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> String {
    format!("[[obstacles]]\nkind = \"polygon\"\npoints = [[{x0:.4}, {y0:.4}], [{x1:.4}, {y0:.4}], [{x1:.4}, {y1:.4}], [{x0:.4}, {y1:.4}]]\n")
}

/// The obstacles of the first four kinds.
fn classic(kind: &str, d: &mut Draw, path: &str) -> String {
    match kind {
        "gap" => {
            let w = d.num("gap_width");
            let r = d.num("obstacle_radius");
            // On the paper's curve the gap sits where it crosses x = 6.
            let yc = if path == "paper" { -0.196 } else { 0.0 };
            circle(6.0, yc + w / 2.0 + r, r) + &circle(6.0, yc - w / 2.0 - r, r)
        }
        "corridor" => {
            let w = d.num("width");
            let l = d.num("length");
            rect(6.0, w / 2.0, 6.0 + l, 3.0) + &rect(6.0, -3.0, 6.0 + l, -w / 2.0)
        }
        "field" => {
            let density = d.num("density");
            let (lo, hi) = match d.param("size") {
                Param::Range { range } => (range[0], range[1]),
                Param::Number(x) => (x, x),
                _ => (0.3, 0.8),
            };
            let n = (density * 12.0 * 8.0).round() as usize;
            let mut placed: Vec<(f64, f64, f64)> = Vec::new();
            let mut tries = 0;
            while placed.len() < n && tries < 2000 {
                tries += 1;
                let r = d.rng.uniform(lo, hi);
                let (x, y) = (d.rng.uniform(3.0, 15.0), d.rng.uniform(-4.0, 4.0));
                // Keep clear of other obstacles and of the target's line.
                let clear = placed
                    .iter()
                    .all(|&(a, b, s)| (a - x).hypot(b - y) > r + s + 0.6)
                    && y.abs() > r + 0.3;
                if clear {
                    placed.push((x, y, r));
                }
            }
            d.drawn.push(("obstacles".into(), placed.len().to_string()));
            placed.iter().map(|&(x, y, r)| circle(x, y, r)).collect()
        }
        _ => String::new(),
    }
}

fn polygon(points: &[(f64, f64)]) -> String {
    let pts: Vec<String> = points
        .iter()
        .map(|(x, y)| format!("[{x:.4}, {y:.4}]"))
        .collect();
    format!(
        "[[obstacles]]\nkind = \"polygon\"\npoints = [{}]\n",
        pts.join(", ")
    )
}

/// Two discs of radius `r` with a gap `w` wide between them, centred on
/// `(x, y)`, the gap's axis along `angle` (rad from +x).
fn disc_pair(x: f64, y: f64, w: f64, r: f64, angle: f64) -> String {
    let (nx, ny) = (-angle.sin(), angle.cos());
    let k = w / 2.0 + r;
    circle(x + k * nx, y + k * ny, r) + &circle(x - k * nx, y - k * ny, r)
}

const LINE_TARGET: &str =
    "target = { path = \"line\", from = [2.0, 0.0], to = [18.0, 0.0], speed = 0.4 }";

/// The world of kind `kind` (the target's path `path` drawn already for
/// the first four).
pub(super) fn world(kind: &str, d: &mut Draw, path: &str) -> World {
    match kind {
        "gaps" => {
            let (w1, w2) = (d.num("gap_width"), d.num("second_width"));
            let (s, off, r) = (d.num("spacing"), d.num("offset"), d.num("obstacle_radius"));
            let obstacles =
                disc_pair(6.0, 0.0, w1, r, 0.0) + &disc_pair(6.0 + 2.0 * r + s, off, w2, r, 0.0);
            World {
                target: Some(LINE_TARGET.into()),
                ..World::obstacles(obstacles)
            }
        }
        "bend" => bend(d),
        "gap_disc" => {
            let (w, after, dr) = (d.num("gap_width"), d.num("after"), d.num("disc_radius"));
            let r = d.num("obstacle_radius");
            let obstacles = disc_pair(6.0, 0.0, w, r, 0.0) + &circle(6.0 + after + dr, 0.0, dr);
            World {
                target: Some(LINE_TARGET.into()),
                ..World::obstacles(obstacles)
            }
        }
        "funnel" => funnel(d),
        "schedule_gap" => {
            let (w, r) = (d.num("gap_width"), d.num("obstacle_radius"));
            let (at, rot, scale) = (d.num("at"), d.num("rotation_deg"), d.num("scale"));
            World {
                target: Some(LINE_TARGET.into()),
                squad: format!(
                    "schedule = [{{ t = {at:.3}, rotation_deg = {rot:.3}, scale = {scale:.3} }}]\n"
                ),
                ..World::obstacles(disc_pair(6.0, 0.0, w, r, 0.0))
            }
        }
        "oblique_gap" => {
            let (w, a, r) = (
                d.num("gap_width"),
                d.num("angle_deg"),
                d.num("obstacle_radius"),
            );
            let a = a.to_radians();
            // The target crosses the gap's centre along its axis.
            let (c, s) = (a.cos(), a.sin());
            let target = format!(
                "target = {{ path = \"polyline\", points = [[2.0, 0.0], [6.0, 0.0], [{:.4}, {:.4}]], speed = 0.4 }}",
                6.0 + 10.0 * c,
                10.0 * s
            );
            // Approached along +x, the gap's axis is turned by a.
            World {
                target: Some(target),
                ..World::obstacles(disc_pair(6.0, 0.0, w, r, a))
            }
        }
        "chase" => {
            // A target that does not stop: caught only by a leader that
            // goes faster than it when it would get away.
            let v = d.num("target_speed");
            let target = match path {
                "circle" => format!("target = {{ path = \"circle\", center = [8.0, 0.0], radius = 8.0, start_deg = 180.0, speed = {v:.4} }}"),
                _ => format!("target = {{ path = \"line\", from = [2.0, 0.0], to = [400.0, 0.0], speed = {v:.4} }}"),
            };
            World {
                target: Some(target),
                ..World::obstacles(String::new())
            }
        }
        "dead_end" => dead_end(d),
        _ => World::obstacles(classic(kind, d, path)),
    }
}

/// A cul-de-sac: a U `width` wide inside and `depth` deep, open toward
/// the squad from x = 4 (three walls 0.4 m thick that meet), and a still
/// target `behind` m beyond its back wall, `offset` m off the axis.
fn dead_end(d: &mut Draw) -> World {
    let (w, depth, behind, off) = (
        d.num("width"),
        d.num("depth"),
        d.num("behind"),
        d.num("offset"),
    );
    let (h, t, x0) = (w / 2.0, 0.4, 4.0);
    let back = x0 + depth;
    let obstacles = rect(x0, h, back + t, h + t)
        + &rect(x0, -h - t, back + t, -h)
        + &rect(back, -h, back + t, h);
    let target = format!(
        "target = {{ path = \"fixed\", point = [{:.4}, {off:.4}] }}",
        back + t + behind
    );
    World {
        target: Some(target),
        ..World::obstacles(obstacles)
    }
}

/// An L-shaped corridor `width` wide: a first leg along +x from x = 4,
/// then a turn to +y; the target drives through it and out.
fn bend(d: &mut Draw) -> World {
    let (w, l1, l2) = (d.num("width"), d.num("leg"), d.num("second_leg"));
    let (h, t) = (w / 2.0, 0.5);
    let (x0, xc) = (4.0, 4.0 + l1);
    let top = l2 + h;
    // The inside of the bend, the outer wall below and beyond it.
    let obstacles = rect(x0, h, xc, top)
        + &rect(x0, -h - t, xc + w + t, -h)
        + &rect(xc + w, -h, xc + w + t, top);
    let target = format!(
        "target = {{ path = \"polyline\", points = [[2.0, 0.0], [{:.4}, 0.0], [{:.4}, {:.4}]], speed = 0.4 }}",
        xc + h,
        xc + h,
        top + 4.0
    );
    World {
        target: Some(target),
        ..World::obstacles(obstacles)
    }
}

/// A funnel: two walls, each bent (a concave polygon), from a mouth
/// `mouth` wide down to a throat `throat` wide that runs on for `length`.
fn funnel(d: &mut Draw) -> World {
    let (w, m, l) = (d.num("throat"), d.num("mouth"), d.num("length"));
    let (h, t) = (w / 2.0, 0.4);
    let (x0, xt, x1) = (4.0, 8.0, 8.0 + l);
    let wall = |s: f64| {
        polygon(&[
            (x0, s * m / 2.0),
            (xt, s * h),
            (x1, s * h),
            (x1, s * (h + t)),
            (xt + t * 0.3, s * (h + t)),
            (x0, s * (m / 2.0 + t)),
        ])
    };
    World {
        target: Some(LINE_TARGET.into()),
        ..World::obstacles(wall(1.0) + &wall(-1.0))
    }
}
