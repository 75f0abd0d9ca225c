//! The rows of the run folder's CSV files, one type each, as the files
//! are written and read (serde, by the `csv` crate): `trace.csv`,
//! `target.csv`, `events.csv`. A column's name is its field's name.

use std::borrow::Cow;

use formica_core::events::Event;
use formica_core::simulation::{RobotSample, Role};
use formica_core::target::TargetState;
use serde::{Deserialize, Serialize};

/// The columns of `trace.csv`, in order: [`TraceLine`]'s fields.
pub const TRACE_COLUMNS: [&str; 22] = [
    "t",
    "squad",
    "id",
    "role",
    "x",
    "y",
    "theta",
    "v",
    "omega",
    "formation",
    "scale",
    "rotation",
    "slot_x",
    "slot_y",
    "goal_x",
    "goal_y",
    "xe",
    "ye",
    "thetae",
    "lyapunov",
    "gap_x",
    "gap_y",
];
/// The columns of `target.csv`: [`TargetRow`]'s fields.
pub const TARGET_COLUMNS: [&str; 7] = ["t", "squad", "x", "y", "theta", "v", "omega"];
/// The columns of `events.csv`: [`EventRow`]'s fields.
pub const EVENT_COLUMNS: [&str; 5] = ["t", "squad", "id", "event", "detail"];

/// A role as the files name it: `leader`, `follower`, `lost`.
pub(crate) mod role_name {
    use formica_core::simulation::Role;
    use serde::{Deserialize, Deserializer, Serializer};

    /// Every role, in the order of their codes (`trace.bin`, Python).
    pub const ROLES: [Role; 3] = [Role::Leader, Role::Follower, Role::Lost];

    /// The role named `name`, if one is.
    pub fn parse(name: &str) -> Option<Role> {
        ROLES.into_iter().find(|r| r.name() == name)
    }

    pub fn serialize<S: Serializer>(r: &Role, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(r.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Role, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(d)?;
        parse(&name).ok_or_else(|| {
            serde::de::Error::custom(format!("role {name:?}: expected leader, follower or lost"))
        })
    }
}

/// One line of `trace.csv`: a robot at a sampled time. Optional values
/// (a follower's slot and goal, a crossing leader's gap) are empty fields.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct TraceLine<'a> {
    pub t: f64,
    pub squad: u32,
    pub id: u32,
    #[serde(with = "role_name")]
    pub role: Role,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub v: f64,
    pub omega: f64,
    #[serde(borrow)]
    pub formation: Cow<'a, str>,
    #[serde(default = "one")]
    pub scale: f64,
    #[serde(default)]
    pub rotation: f64,
    pub slot_x: Option<f64>,
    pub slot_y: Option<f64>,
    pub goal_x: Option<f64>,
    pub goal_y: Option<f64>,
    #[serde(default)]
    pub xe: f64,
    #[serde(default)]
    pub ye: f64,
    #[serde(default)]
    pub thetae: f64,
    #[serde(default)]
    pub lyapunov: f64,
    pub gap_x: Option<f64>,
    pub gap_y: Option<f64>,
}

fn one() -> f64 {
    1.0
}

impl<'a> TraceLine<'a> {
    /// The line of sample `s`, whose formation is named `formation`.
    pub fn of(s: &RobotSample, formation: &'a str) -> TraceLine<'a> {
        TraceLine {
            t: s.t,
            squad: s.squad.0,
            id: s.id.0,
            role: s.role,
            x: s.pose.pos.x,
            y: s.pose.pos.y,
            theta: s.pose.theta,
            v: s.cmd.v,
            omega: s.cmd.omega,
            formation: Cow::Borrowed(formation),
            scale: s.scale,
            rotation: s.rotation,
            slot_x: s.slot.map(|p| p.x),
            slot_y: s.slot.map(|p| p.y),
            goal_x: s.goal.map(|p| p.x),
            goal_y: s.goal.map(|p| p.y),
            xe: s.error.x,
            ye: s.error.y,
            thetae: s.error.theta,
            lyapunov: s.lyapunov,
            gap_x: s.gap.map(|p| p.x),
            gap_y: s.gap.map(|p| p.y),
        }
    }
}

/// One robot at one sampled time, read back from the trace.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub t: f64,
    pub squad: u32,
    pub id: u32,
    pub role: Role,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub v: f64,
    pub omega: f64,
    /// The formation's name, as `world.json` lists the squad's formations.
    pub formation: String,
    pub scale: f64,
    pub rotation: f64,
    pub slot: Option<(f64, f64)>,
    pub goal: Option<(f64, f64)>,
    pub xe: f64,
    pub ye: f64,
    pub thetae: f64,
    pub lyapunov: f64,
    pub gap: Option<(f64, f64)>,
}

/// Both coordinates of a point, or none (a NaN in `trace.bin` is none).
pub(crate) fn pair(x: Option<f64>, y: Option<f64>) -> Option<(f64, f64)> {
    match (x, y) {
        (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Some((x, y)),
        _ => None,
    }
}

impl From<TraceLine<'_>> for Row {
    fn from(l: TraceLine) -> Row {
        Row {
            t: l.t,
            squad: l.squad,
            id: l.id,
            role: l.role,
            x: l.x,
            y: l.y,
            theta: l.theta,
            v: l.v,
            omega: l.omega,
            formation: l.formation.into_owned(),
            scale: l.scale,
            rotation: l.rotation,
            slot: pair(l.slot_x, l.slot_y),
            goal: pair(l.goal_x, l.goal_y),
            xe: l.xe,
            ye: l.ye,
            thetae: l.thetae,
            lyapunov: l.lyapunov,
            gap: pair(l.gap_x, l.gap_y),
        }
    }
}

/// All robots at one sampled time.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub t: f64,
    pub robots: Vec<Row>,
}

impl Frame {
    pub fn leader(&self, squad: u32) -> Option<&Row> {
        (self.robots.iter()).find(|r| r.squad == squad && r.role == Role::Leader)
    }
}

/// The columns of `scans.csv`: [`ScanRow`]'s fields.
pub const SCAN_COLUMNS: [&str; 5] = ["t", "id", "ray", "distance", "obstacle"];

/// One beam of a leader's range scan at a sampled time, as it read it:
/// ray `ray` (counter-clockwise from the right edge of the field of view,
/// `world.json`'s sensor), the distance read (the range when it saw
/// nothing), the obstacle it hit (none when it saw nothing or dropped out).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanRow {
    pub t: f64,
    pub id: u32,
    pub ray: u32,
    pub distance: f64,
    pub obstacle: Option<u32>,
}

/// The columns of `estimate.csv`: [`EstimateRow`]'s fields.
pub const ESTIMATE_COLUMNS: [&str; 12] = [
    "t",
    "id",
    "est_x",
    "est_y",
    "est_theta",
    "est_sd_x",
    "est_sd_y",
    "est_sd_theta",
    "err_x",
    "err_y",
    "err_theta",
    "nees",
];

/// One line of `estimate.csv`: a robot's estimate of its pose at a
/// sampled time (the truth is its `trace.csv` row), its standard
/// deviations, its error (estimate less truth) and its normalised
/// estimation error squared.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EstimateRow {
    pub t: f64,
    pub id: u32,
    pub est_x: f64,
    pub est_y: f64,
    pub est_theta: f64,
    pub est_sd_x: f64,
    pub est_sd_y: f64,
    pub est_sd_theta: f64,
    pub err_x: f64,
    pub err_y: f64,
    pub err_theta: f64,
    pub nees: f64,
}

impl EstimateRow {
    /// The row of the robot sampled as `s` whose estimate is `e`.
    pub fn of(s: &RobotSample, e: &formica_core::localization::Estimate) -> EstimateRow {
        let sd = e.sd();
        EstimateRow {
            t: s.t,
            id: s.id.0,
            est_x: e.pose.pos.x,
            est_y: e.pose.pos.y,
            est_theta: e.pose.theta,
            est_sd_x: sd[0],
            est_sd_y: sd[1],
            est_sd_theta: sd[2],
            err_x: e.pose.pos.x - s.pose.pos.x,
            err_y: e.pose.pos.y - s.pose.pos.y,
            err_theta: formica_core::geometry::wrap_angle(e.pose.theta - s.pose.theta),
            nees: e.nees(s.pose).min(1e12),
        }
    }
}

/// One line of `target.csv`: a target at a sampled time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetRow {
    pub t: f64,
    pub squad: u32,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    /// m/s
    #[serde(default)]
    pub v: f64,
    /// rad/s
    #[serde(default)]
    pub omega: f64,
}

impl TargetRow {
    /// The row of squad `squad`'s target in state `ts` at time `t`.
    pub fn of(t: f64, squad: u32, ts: &TargetState) -> TargetRow {
        TargetRow {
            t,
            squad,
            x: ts.pose.pos.x,
            y: ts.pose.pos.y,
            theta: ts.pose.theta,
            v: ts.v,
            omega: ts.omega,
        }
    }
}

/// One line of `events.csv`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EventRow {
    pub t: f64,
    pub squad: u32,
    /// The robot, if the event is one robot's.
    pub id: Option<u32>,
    /// Its kind, as `EventKind::name` gives it.
    #[serde(rename = "event")]
    pub kind: String,
    #[serde(default)]
    pub detail: String,
}

impl EventRow {
    pub fn of(e: &Event) -> EventRow {
        EventRow {
            t: e.t,
            squad: e.squad.0,
            id: e.robot.map(|r| r.0),
            kind: e.kind.name().to_string(),
            detail: e.detail.clone(),
        }
    }
}

/// Groups rows, in time order, into frames.
pub(crate) fn push_row(frames: &mut Vec<Frame>, row: Row) {
    match frames.last_mut() {
        Some(f) if f.t == row.t => f.robots.push(row),
        _ => frames.push(Frame {
            t: row.t,
            robots: vec![row],
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The header serde writes for `row`.
    fn header_of<S: Serialize>(row: S) -> String {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(row).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        text.lines().next().unwrap().to_string()
    }

    #[test]
    fn the_written_headers_are_the_rows_fields() {
        let line = TraceLine::of(&RobotSample::default(), "triangle");
        assert_eq!(header_of(&line), TRACE_COLUMNS.join(","));
        let target = TargetRow {
            t: 0.0,
            squad: 0,
            x: 0.0,
            y: 0.0,
            theta: 0.0,
            v: 0.0,
            omega: 0.0,
        };
        assert_eq!(header_of(target), TARGET_COLUMNS.join(","));
        let event = EventRow {
            t: 0.0,
            squad: 0,
            id: None,
            kind: String::new(),
            detail: String::new(),
        };
        assert_eq!(header_of(&event), EVENT_COLUMNS.join(","));
    }

    #[test]
    fn a_trace_line_reads_back_as_written_quoted_text_included() {
        let s = RobotSample {
            t: 0.1 + 0.2,
            role: Role::Follower,
            goal: Some(formica_core::geometry::Vec2::new(1e-7, -3.5)),
            ..RobotSample::default()
        };
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(TraceLine::of(&s, "wide, \"custom\"\nshape"))
            .unwrap();
        let bytes = w.into_inner().unwrap();
        let mut r = csv::Reader::from_reader(&bytes[..]);
        let head = r.headers().unwrap().clone();
        let back: Vec<Row> = (r.records())
            .map(|rec| Row::from(rec.unwrap().deserialize::<TraceLine>(Some(&head)).unwrap()))
            .collect();
        assert_eq!(back.len(), 1);
        assert_eq!(back[0].t, 0.1 + 0.2, "full precision");
        assert_eq!(back[0].role, Role::Follower);
        assert_eq!(back[0].formation, "wide, \"custom\"\nshape");
        assert_eq!((back[0].goal, back[0].slot), (Some((1e-7, -3.5)), None));
    }
}
