//! The formation a passage is crossed in (issue #15): the widest of the
//! squad's list whose footprint fits the passage's width, the travel
//! formation first, shrunk if need be before its shape switches.
//!
//! A formation's footprint across the leader's heading is its widest slot
//! offset at its scale and rotation, plus a robot's radius and margin on
//! each side. A schedule (scale, rotation) is the travel formation's: in a
//! passage the formation commanded is unrotated, a formation of the list
//! at its own spacing, the travel formation at its scheduled scale or
//! shrunk below it.

use super::{Formation, Slot};

/// A formation as the leader commands it: its index in the squad's table,
/// the factor on its slots' ranges and the turn of their bearings (rad).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Commanded {
    pub formation: usize,
    pub scale: f64,
    pub rotation: f64,
}

/// What a squad may cross a passage in.
#[derive(Clone, Copy, Debug)]
pub struct PassageFit<'a> {
    /// The squad's formations.
    pub table: &'a [Formation],
    /// The travel formation as its schedule has it now.
    pub travel: Commanded,
    /// The formations the squad may cross in (indices into `table`).
    pub list: &'a [usize],
    /// The one it crosses in when none of the others fits (the line).
    pub crossing: usize,
    /// A robot's radius, and the margin it asks for on each side, m.
    pub radius: f64,
    pub margin: f64,
    /// The least fraction of its scale a formation shrinks to before the
    /// next narrower one is taken (1: none shrinks).
    pub shrink_to: f64,
}

/// Half the width, m, of the slots of `f` across the leader's heading at
/// `scale` and `rotation`.
pub fn half_width(f: &Formation, scale: f64, rotation: f64) -> f64 {
    let (s, c) = rotation.sin_cos();
    (f.slots.iter())
        .map(|sl| {
            let o = sl.offset();
            (o.x * s + o.y * c).abs() * scale
        })
        .fold(0.0, f64::max)
}

/// The least scale `f` may shrink to from `full`: `shrink_to` of it, and
/// no nearer together than two robots that each ask `clear` m round them
/// (in a passage and at rest alike).
pub(crate) fn least_scale(f: &Formation, full: f64, shrink_to: f64, clear: f64) -> f64 {
    (full * shrink_to).max(2.0 * clear / least_spacing(&f.slots))
}

/// The least distance between two of the slots of `f` or a slot and the
/// leader, m, at scale 1.
fn least_spacing(slots: &[Slot]) -> f64 {
    let mut least = f64::INFINITY;
    for (i, a) in slots.iter().enumerate() {
        least = least.min(a.range);
        for b in &slots[i + 1..] {
            least = least.min(a.offset().distance(b.offset()));
        }
    }
    least
}

impl PassageFit<'_> {
    /// What a robot asks for on each side of its centre, m.
    fn clear(&self) -> f64 {
        self.radius + self.margin
    }

    /// Half the corridor the travel formation sweeps as scheduled, m.
    pub fn corridor_half(&self) -> f64 {
        let t = self.travel;
        half_width(&self.table[t.formation], t.scale, t.rotation) + self.radius + self.margin
    }

    /// Whether the travel formation, as scheduled, fits a passage `width`
    /// m wide.
    pub fn travel_fits(&self, width: f64) -> bool {
        2.0 * self.corridor_half() <= width
    }

    /// The largest scale of `f` at most `full`, and no less than
    /// `shrink_to` of it, at which `f` unrotated fits within `half` m of
    /// the passage's middle with its robots `2 clear` apart.
    fn scale_to_fit(&self, f: &Formation, full: f64, half: f64) -> Option<f64> {
        let hw = half_width(f, 1.0, 0.0);
        let s = if hw > 0.0 {
            (half / hw).min(full)
        } else {
            full
        };
        let least = least_scale(f, full, self.shrink_to, self.clear());
        (half >= 0.0 && s >= least - 1e-12).then_some(s)
    }

    /// What a passage `width` m wide is crossed in: the travel formation
    /// as scheduled if it fits; else shrunk, unrotated, if it fits at
    /// `shrink_to` of its scale or more; else the widest formation of the
    /// list that fits at its own spacing (or shrunk as far); else the
    /// crossing formation.
    pub fn choose(&self, width: f64) -> Commanded {
        if self.travel_fits(width) {
            return self.travel;
        }
        let half = 0.5 * width - self.clear();
        let t = self.travel.formation;
        if let Some(scale) = self.scale_to_fit(&self.table[t], self.travel.scale, half) {
            return Commanded {
                formation: t,
                scale,
                rotation: 0.0,
            };
        }
        let widest = (self.list.iter().copied())
            .filter(|&k| k != t && k < self.table.len())
            .filter_map(|k| {
                let f = &self.table[k];
                self.scale_to_fit(f, 1.0, half)
                    .map(|s| (half_width(f, 1.0, 0.0), k, s))
            })
            .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
        let (formation, scale) = widest.map_or((self.crossing, 1.0), |(_, k, s)| (k, s));
        Commanded {
            formation,
            scale,
            rotation: 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formation::Shape;

    fn table() -> Vec<Formation> {
        vec![
            Formation::build("triangle", &Shape::Triangle, 5, 1.0),
            Formation::build("line", &Shape::Line, 5, 1.0),
            Formation::build("columns", &Shape::Columns, 5, 1.0),
        ]
    }

    fn fit<'a>(table: &'a [Formation], list: &'a [usize], shrink_to: f64) -> PassageFit<'a> {
        PassageFit {
            table,
            travel: Commanded {
                formation: 0,
                scale: 1.0,
                rotation: 0.0,
            },
            list,
            crossing: 1,
            radius: 0.15,
            margin: 0.1,
            shrink_to,
        }
    }

    #[test]
    fn half_width_turns_with_the_rotation() {
        let t = table();
        // Eq 10's triangle: its widest slots are 1 m to either side.
        assert!((half_width(&t[0], 1.0, 0.0) - 1.0).abs() < 1e-12);
        assert!((half_width(&t[0], 0.5, 0.0) - 0.5).abs() < 1e-12);
        // The line is no width straight behind, its length turned across.
        assert!(half_width(&t[1], 1.0, 0.0) < 1e-12);
        let across = half_width(&t[1], 1.0, std::f64::consts::FRAC_PI_2);
        assert!((across - 5.0).abs() < 1e-9, "{across}");
    }

    #[test]
    fn the_travel_formation_as_scheduled_where_it_fits() {
        let t = table();
        let f = fit(&t, &[1], 0.6);
        // Its corridor: 1 m either side and 0.25 m of clearance.
        assert!((f.corridor_half() - 1.25).abs() < 1e-12);
        assert_eq!(f.choose(2.5), f.travel);
        assert_eq!(f.choose(10.0), f.travel);
    }

    #[test]
    fn it_shrinks_before_its_shape_switches() {
        let t = table();
        let f = fit(&t, &[1], 0.6);
        // 2 m wide: the triangle fits at 0.75 of its scale.
        let c = f.choose(2.0);
        assert_eq!(c.formation, 0);
        assert!((c.scale - 0.75).abs() < 1e-12, "{c:?}");
        // 1.6 m: it would need 0.55, under 0.6: the line.
        assert_eq!(f.choose(1.6).formation, 1);
        assert_eq!(f.choose(1.6).scale, 1.0);
        // No shrinking allowed: the line at once.
        assert_eq!(fit(&t, &[1], 1.0).choose(2.0).formation, 1);
    }

    #[test]
    fn a_shrink_keeps_the_robots_apart() {
        let t = table();
        // A shrink as far as a quarter is allowed, but the slots 1 m apart
        // at scale 1 may come no nearer than two robots' clearance (0.5 m).
        let f = fit(&t, &[1], 0.25);
        assert_eq!(f.choose(2.0).formation, 0);
        assert_eq!(f.choose(1.3).formation, 1, "0.4 of its scale: too close");
    }

    #[test]
    fn the_widest_of_the_list_that_fits() {
        let t = table();
        let f = fit(&t, &[2, 1], 1.0);
        // Columns are 0.5 m either side: 1.5 m of passage holds them.
        assert_eq!(f.choose(1.6).formation, 2);
        assert_eq!(f.choose(1.4).formation, 1);
        // Listed in any order, the widest wins.
        assert_eq!(fit(&t, &[1, 2], 1.0).choose(1.6).formation, 2);
    }

    #[test]
    fn a_schedule_is_the_travel_formations_alone() {
        let t = table();
        let mut f = fit(&t, &[1], 1.0);
        f.travel = Commanded {
            formation: 0,
            scale: 1.4,
            rotation: 0.5,
        };
        // The travel formation fits as scheduled: kept, rotation and all.
        assert_eq!(f.choose(10.0), f.travel);
        // It does not: the line, unscaled and unrotated.
        let c = f.choose(1.0);
        assert_eq!((c.formation, c.scale, c.rotation), (1, 1.0, 0.0));
    }

    #[test]
    fn nothing_fits_the_crossing_formation_still_is_commanded() {
        let t = table();
        let c = fit(&t, &[2], 0.6).choose(0.3);
        assert_eq!((c.formation, c.scale), (1, 1.0));
    }
}
