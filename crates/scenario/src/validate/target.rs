//! A squad's target: its path (the paper's curve, a formula typed in the
//! file, a line, circle, polyline or fixed point) and speed.

use std::f64::consts::PI;
use std::sync::Arc;

use exmex::prelude::*;
use formica_core::target::{GraphFn, Path, Target};

use super::{finite, point};
use crate::invalid::{ensure, invalid, non_negative, positive, Check};
use crate::schema;

fn need<T: Copy>(key: &str, v: Option<T>, path: &str) -> Check<T> {
    match v {
        Some(v) => Ok(v),
        None => invalid(key, "(missing)", format!("a value for path = {path:?}")),
    }
}

pub(super) fn target(key: &str, t: &schema::Target) -> Check<Target> {
    let speed = non_negative(&format!("{key}.speed"), t.speed)?;
    let delay = non_negative(&format!("{key}.start_delay"), t.start_delay)?;
    let k = |s: &str| format!("{key}.{s}");
    let path = match t.path.as_str() {
        "paper" => {
            let [x0, x1] = t.x_range.unwrap_or([0.0, 5.0 * PI]);
            x_range(&k("x_range"), x0, x1)?;
            Path::paper(x0, x1)
        }
        "formula" => {
            let Some(text) = &t.formula else {
                return invalid(
                    k("formula"),
                    "(missing)",
                    "an expression in x, e.g. \"4*sin(x)/(0.95*x)\"",
                );
            };
            let [x0, x1] = need(&k("x_range"), t.x_range, "formula")?;
            x_range(&k("x_range"), x0, x1)?;
            Path::Graph {
                f: formula(&k("formula"), text, x0, x1)?,
                x0,
                x1,
                label: text.clone(),
            }
        }
        "line" => {
            let from = point(&k("from"), need(&k("from"), t.from, "line")?)?;
            let to = point(&k("to"), need(&k("to"), t.to, "line")?)?;
            ensure(
                from != to,
                &k("to"),
                format!("{to:?}"),
                "a point other than `from`",
            )?;
            Path::Line { from, to }
        }
        "circle" => Path::Circle {
            center: point(&k("center"), need(&k("center"), t.center, "circle")?)?,
            radius: positive(&k("radius"), need(&k("radius"), t.radius, "circle")?)?,
            start: finite(&k("start_deg"), t.start_deg.unwrap_or(0.0))?.to_radians(),
            ccw: !t.clockwise.unwrap_or(false),
        },
        "polyline" => {
            let Some(points) = &t.points else {
                return invalid(
                    k("points"),
                    "(missing)",
                    "a list of [x, y] waypoints for path = \"polyline\"",
                );
            };
            ensure(
                points.len() >= 2,
                &k("points"),
                format!("{} points", points.len()),
                "at least 2 waypoints",
            )?;
            let pts = points
                .iter()
                .enumerate()
                .map(|(i, p)| point(&format!("{key}.points[{i}]"), *p))
                .collect::<Check<Vec<_>>>()?;
            Path::Polyline {
                points: pts,
                looped: t.looped.unwrap_or(false),
            }
        }
        "fixed" => Path::Fixed {
            point: point(&k("point"), need(&k("point"), t.point, "fixed")?)?,
            heading: finite(&k("heading_deg"), t.heading_deg.unwrap_or(0.0))?.to_radians(),
        },
        other => {
            return invalid(
                k("path"),
                format!("{other:?}"),
                "one of \"paper\", \"formula\", \"line\", \"circle\", \"polyline\", \"fixed\"",
            )
        }
    };
    Ok(Target::new(path, speed, delay))
}

fn x_range(key: &str, x0: f64, x1: f64) -> Check<()> {
    ensure(
        x0.is_finite() && x1.is_finite() && x0 != x1,
        key,
        format!("[{x0}, {x1}]"),
        "[x_start, x_end] with two different finite numbers",
    )
}

/// Compiles `y = f(x)` and checks it is defined all along [x0, x1].
fn formula(key: &str, text: &str, x0: f64, x1: f64) -> Check<GraphFn> {
    let n = text.chars().count();
    // The parser's time grows faster than the length (40,000 terms: 6 s).
    let most = crate::limits::FORMULA_CHARS;
    if n > most {
        return invalid(
            key,
            format!("a formula of {n} characters"),
            format!("at most {most} characters"),
        );
    }
    let expr = match exmex::parse::<f64>(&plain_numbers(text)) {
        Ok(e) => e,
        Err(e) => {
            return invalid(
                key,
                format!("{text:?}"),
                format!("an expression in x ({e})"),
            )
        }
    };
    let vars = expr.var_names().to_vec();
    ensure(
        vars.iter().all(|v| v == "x"),
        key,
        format!("{text:?}"),
        &format!(
            "an expression in the one variable x (found {})",
            vars.join(", ")
        ),
    )?;
    let uses_x = !vars.is_empty();
    let f = move |x: f64| {
        let args: &[f64] = if uses_x { &[x] } else { &[] };
        expr.eval(args).unwrap_or(f64::NAN)
    };
    let samples = 1000;
    let undefined = |x: f64, y: f64| {
        invalid(
            key,
            format!("{text:?}"),
            format!("an expression defined on all of x_range (it gives {y} at x = {x}; start x_range just after a singular point, or use path = \"paper\" for the paper's curve)"),
        )
    };
    let at = |i: usize| x0 + (x1 - x0) * i as f64 / samples as f64;
    let mut last = f(x0);
    if !last.is_finite() {
        return undefined(x0, last);
    }
    for i in 1..=samples {
        let (a, b) = (at(i - 1), at(i));
        let y = f(b);
        if !y.is_finite() {
            return undefined(b, y);
        }
        // Between two samples the curve may cross a pole (tan x at π/2)
        // or step: the jump then stays as the interval is halved, where a
        // continuous curve's shrinks.
        if (y - last).abs() > JUMP_M {
            if let Some((x, jump)) = discontinuity(&f, (a, last), (b, y)) {
                return invalid(
                    key,
                    format!("{text:?}"),
                    format!("an expression continuous on all of x_range (it jumps by {jump:.3e} m near x = {x:.6}: a pole or a step; the target would leap)"),
                );
            }
        }
        last = y;
    }
    Ok(Arc::new(f))
}

/// A jump between two samples of a formula's curve bigger than this, m,
/// is looked at more closely ([`discontinuity`]).
const JUMP_M: f64 = 0.5;

/// Where `f` jumps between `(a, fa)` and `(b, fb)`: the interval halved
/// 60 times toward the bigger jump (or an undefined value); the place
/// and the jump if it is still more than a tenth of [`JUMP_M`] there.
fn discontinuity(
    f: &impl Fn(f64) -> f64,
    (mut a, mut fa): (f64, f64),
    (mut b, mut fb): (f64, f64),
) -> Option<(f64, f64)> {
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let fm = f(m);
        if !fm.is_finite() {
            return Some((m, f64::INFINITY));
        }
        if (fm - fa).abs() >= (fb - fm).abs() {
            (b, fb) = (m, fm);
        } else {
            (a, fa) = (m, fm);
        }
    }
    let jump = (fb - fa).abs();
    (jump > 0.1 * JUMP_M).then_some((0.5 * (a + b), jump))
}

/// `text` with every number in scientific notation (`1e-3`, `2.5E+2`)
/// written out in decimals, which the formula parser reads (it takes the
/// `e` for a name). A number is one that starts after no letter, digit,
/// `_` or `.`; its exponent needs a digit.
fn plain_numbers(text: &str) -> std::borrow::Cow<'_, str> {
    let b = text.as_bytes();
    let mut out = String::new();
    let (mut i, mut copied) = (0, 0);
    while i < b.len() {
        let starts = (b[i].is_ascii_digit() || b[i] == b'.')
            && (i == 0
                || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_' || b[i - 1] == b'.'));
        if !starts {
            i += 1;
            continue;
        }
        let mut j = i;
        while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
            j += 1;
        }
        let mut k = j;
        if k < b.len() && (b[k] == b'e' || b[k] == b'E') {
            k += 1;
            if k < b.len() && (b[k] == b'+' || b[k] == b'-') {
                k += 1;
            }
            let digits = k;
            while k < b.len() && b[k].is_ascii_digit() {
                k += 1;
            }
            if k > digits {
                if let Ok(v) = text[i..k].parse::<f64>() {
                    out.push_str(&text[copied..i]);
                    // Display writes every digit, never an exponent.
                    out.push_str(&format!("({v})"));
                    copied = k;
                }
                i = k;
                continue;
            }
        }
        i = j;
    }
    if copied == 0 {
        return std::borrow::Cow::Borrowed(text);
    }
    out.push_str(&text[copied..]);
    std::borrow::Cow::Owned(out)
}

/// Each squad's target path, walked in 0.25 m steps for the run's
/// duration: a warning where it enters an obstacle (the leader cannot
/// catch a target inside one). Large swarms are sampled, not walked.
pub(super) fn path_warnings(cfg: &formica_core::config::SimConfig) -> Vec<String> {
    if cfg.obstacles.is_empty() {
        return Vec::new();
    }
    let world = formica_core::world::World::new(cfg.obstacles.clone());
    let mut out = Vec::new();
    for (k, sq) in cfg.squads.iter().enumerate().take(200) {
        let mut t = sq.target.clone();
        let speed = t.speed.max(1e-9);
        let dt = 0.25 / speed;
        let steps = ((cfg.duration / dt) as usize).min(4000);
        for _ in 0..=steps {
            let p = t.state().pose.pos;
            if world.clearance_within(p, 1.0) < 0.0 {
                out.push(format!("squads[{k}].target: its path passes through an obstacle near ({:.2}, {:.2}); while it is inside, the leader cannot reach it (a catch before or after is still possible)", p.x, p.y));
                break;
            }
            if t.finished() {
                break;
            }
            t.advance(dt);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{formula, plain_numbers};

    #[test]
    fn a_formula_in_scientific_notation_is_the_same_curve() {
        let Ok(a) = formula("f", "1e-3*x+sin(x)", 0.0, 5.0) else {
            panic!("1e-3 refused")
        };
        let Ok(b) = formula("f", "0.001*x+sin(x)", 0.0, 5.0) else {
            panic!("0.001 refused")
        };
        for x in [0.0, 0.7, 2.5, 5.0] {
            assert_eq!(a(x).to_bits(), b(x).to_bits(), "{x}");
        }
    }

    #[test]
    fn scientific_numbers_are_written_out_and_names_left_alone() {
        assert_eq!(plain_numbers("1e-3*x"), "(0.001)*x");
        assert_eq!(plain_numbers("x*2.5E+2-3e2"), "x*(250)-(300)");
        assert_eq!(plain_numbers(".5e1+x"), "(5)+x");
        // Not numbers in scientific notation: left as they are.
        for same in ["exp(x)", "2*exp(x/1e)", "x", "3.5*x", "sin(x)^2e", "1e*x"] {
            assert_eq!(plain_numbers(same), same);
        }
    }
}
