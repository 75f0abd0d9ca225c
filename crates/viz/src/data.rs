//! A finished run read back from its files (the output contract, read by
//! `formica_scenario::output::read`): its frames, targets, events and
//! world, and what the pictures ask of them.

use std::path::Path;

use formica_scenario::output::{self, ReadError, TraceFormat};
use serde_json::Value;

use crate::VizError;

pub use formica_scenario::output::{EventRow, Frame, Row, TargetRow};

/// An obstacle of `world.json`.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    Circle { center: (f64, f64), radius: f64 },
    Polygon(Vec<(f64, f64)>),
    Segment((f64, f64), (f64, f64)),
}

/// A run, read back.
#[derive(Clone, Debug)]
pub struct RunData {
    pub world: Value,
    pub obstacles: Vec<Shape>,
    pub frames: Vec<Frame>,
    pub targets: Vec<TargetRow>,
    pub events: Vec<EventRow>,
    /// Each robot's estimate of its pose, if the run localized them.
    pub estimates: Vec<formica_scenario::output::EstimateRow>,
    /// What the leaders read, beam by beam (`scans.csv`; empty in a run
    /// from before it was written).
    pub scans: Vec<formica_scenario::output::ScanRow>,
    /// How far a value read back may be from the one computed, m (or
    /// m/s): 0 for `trace.csv` (shortest round-trip decimals), a few f32
    /// ulps of the largest coordinate for `trace.bin`.
    pub resolution: f64,
    /// `targets` by squad, made when first asked for
    /// ([`RunData::target_tracks`]).
    tracks: std::sync::OnceLock<Vec<(u32, Vec<TargetRow>)>>,
}

fn pt(v: &Value) -> Option<(f64, f64)> {
    Some((v.get(0)?.as_f64()?, v.get(1)?.as_f64()?))
}

fn parse_obstacles(world: &Value) -> Vec<Shape> {
    let Some(list) = world["obstacles"].as_array() else {
        return Vec::new();
    };
    list.iter()
        .filter_map(|o| match o["kind"].as_str()? {
            "circle" => Some(Shape::Circle {
                center: pt(&o["center"])?,
                radius: o["radius"].as_f64()?,
            }),
            "polygon" => Some(Shape::Polygon(
                o["points"].as_array()?.iter().filter_map(pt).collect(),
            )),
            "segment" => Some(Shape::Segment(pt(&o["from"])?, pt(&o["to"])?)),
            _ => None,
        })
        .collect()
}

impl RunData {
    /// Reads the run in `dir`.
    pub fn read(dir: &Path) -> Result<RunData, VizError> {
        let files = output::read(dir).map_err(|e| match e {
            ReadError::Io(file, why) => VizError::Read(file, why),
            ReadError::Format(m) => VizError::Format(m),
        })?;
        let name = match files.format {
            TraceFormat::Csv => output::TRACE_CSV,
            TraceFormat::Binary => output::TRACE_BIN,
        };
        if files.frames.is_empty() {
            return Err(VizError::Format(format!("{name} has no rows")));
        }
        let resolution = match files.format {
            TraceFormat::Csv => 0.0,
            TraceFormat::Binary => {
                let big = (files.frames.iter().flat_map(|f| &f.robots))
                    .map(|r| r.x.abs().max(r.y.abs()).max(r.v.abs()))
                    .filter(|m| m.is_finite())
                    .fold(1.0, f64::max);
                8.0 * f32::EPSILON as f64 * big
            }
        };
        Ok(RunData {
            obstacles: parse_obstacles(&files.world),
            world: files.world,
            frames: files.frames,
            targets: files.targets,
            events: files.events,
            estimates: files.estimates,
            scans: files.scans,
            resolution,
            tracks: Default::default(),
        })
    }

    /// Robot `id`'s recorded scan at time `t` (`scans.csv`'s rows, ray
    /// by ray; none if it recorded none then).
    pub fn scan_of(&self, id: u32, t: f64) -> &[formica_scenario::output::ScanRow] {
        // Written in time order, leaders by id at each time.
        let lo = (self.scans).partition_point(|r| (r.t, r.id) < (t, id));
        let n = self.scans[lo..].partition_point(|r| r.t == t && r.id == id);
        &self.scans[lo..lo + n]
    }

    /// Robot `id`'s rays at time `t` from pose `p` into `beams`: as it
    /// read them, or, in a run with no `scans.csv` then, `sensor` re-cast
    /// on `world` (which shows what the sensor could see, not noise or
    /// dropouts).
    pub fn rays(
        &self,
        (id, t, p): (u32, f64, formica_core::robot::Pose),
        world: &formica_core::world::World,
        sensor: &formica_core::sensing::RangeSensor,
        beams: &mut Vec<formica_core::sensing::Beam>,
    ) {
        let read = self.scan_of(id, t);
        if read.is_empty() {
            return sensor.scan(world, p, beams);
        }
        beams.clear();
        beams.extend(read.iter().map(|r| formica_core::sensing::Beam {
            bearing: sensor.bearing(r.ray as usize),
            distance: r.distance,
            obstacle: r.obstacle.map(formica_core::world::ObstacleId),
        }));
    }

    pub fn num(&self, key: &str) -> f64 {
        self.world[key].as_f64().unwrap_or(f64::NAN)
    }

    pub fn robot_radius(&self) -> f64 {
        self.world["robot_radius"].as_f64().unwrap_or(0.15)
    }

    /// Every robot id, in order.
    pub fn ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self
            .frames
            .iter()
            .flat_map(|f| f.robots.iter().map(|r| r.id))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// The rows of robot `id`, in time order.
    pub fn series(&self, id: u32) -> Vec<&Row> {
        self.frames
            .iter()
            .filter_map(|f| f.robots.iter().find(|r| r.id == id))
            .collect()
    }

    /// Each squad's target samples in time order, squads in id order: a
    /// run of several squads draws every target, not only squad 0's.
    pub fn target_tracks(&self) -> &[(u32, Vec<TargetRow>)] {
        self.tracks.get_or_init(|| {
            let mut tracks: std::collections::BTreeMap<u32, Vec<TargetRow>> = Default::default();
            for t in &self.targets {
                tracks.entry(t.squad).or_default().push(*t);
            }
            for track in tracks.values_mut() {
                track.sort_by(|a, b| a.t.total_cmp(&b.t));
            }
            tracks.into_iter().collect()
        })
    }

    /// The target of `squad` at the sample nearest `t`.
    pub fn target_at(&self, squad: u32, t: f64) -> Option<TargetRow> {
        let tracks = self.target_tracks();
        let (_, track) = tracks.iter().find(|(s, _)| *s == squad)?;
        nearest(track, t)
    }

    /// Every squad's target at the sample nearest `t`, squads in id order.
    pub fn targets_at(&self, t: f64) -> impl Iterator<Item = (u32, TargetRow)> + '_ {
        (self.target_tracks().iter()).filter_map(move |(s, track)| Some((*s, nearest(track, t)?)))
    }

    /// Intervals [start, end] between `crossing_started` and
    /// `crossing_ended` of squad 0 (an open one ends with the run).
    pub fn crossings(&self) -> Vec<(f64, f64)> {
        let end = self.frames.last().map_or(0.0, |f| f.t);
        let mut out = Vec::new();
        let mut open = None;
        for e in self.events.iter().filter(|e| e.squad == 0) {
            match e.kind.as_str() {
                "crossing_started" => open = Some(e.t),
                "crossing_ended" | "gap_refused" => {
                    if let Some(s) = open.take() {
                        out.push((s, e.t));
                    }
                }
                _ => {}
            }
        }
        if let Some(s) = open {
            out.push((s, end));
        }
        out
    }

    /// When squad 0 caught its target, if it did.
    pub fn catch_time(&self) -> Option<f64> {
        self.events.iter().find(|e| e.kind == "caught").map(|e| e.t)
    }

    /// The world's bounding box around everything drawn, with a margin.
    pub fn bounds(&self) -> ((f64, f64), (f64, f64)) {
        let mut xs: Vec<f64> = Vec::new();
        let mut ys: Vec<f64> = Vec::new();
        for f in &self.frames {
            for r in &f.robots {
                xs.push(r.x);
                ys.push(r.y);
            }
        }
        for t in &self.targets {
            xs.push(t.x);
            ys.push(t.y);
        }
        for o in &self.obstacles {
            let pts: Vec<(f64, f64)> = match o {
                Shape::Circle { center, radius } => vec![
                    (center.0 - radius, center.1 - radius),
                    (center.0 + radius, center.1 + radius),
                ],
                Shape::Polygon(p) => p.clone(),
                Shape::Segment(a, b) => vec![*a, *b],
            };
            for (x, y) in pts {
                xs.push(x);
                ys.push(y);
            }
        }
        let lo = |v: &[f64]| {
            v.iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(f64::INFINITY, f64::min)
        };
        let hi = |v: &[f64]| {
            v.iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let m = 0.8;
        // Nothing finite to frame (a run whose every position is NaN):
        // a few metres round the origin, so that a picture is still made.
        let span = |v: &[f64]| match (lo(v), hi(v)) {
            (a, b) if a.is_finite() && b.is_finite() => (a - m, b + m),
            _ => (-2.0, 2.0),
        };
        (span(&xs), span(&ys))
    }
}

/// The sample of a target's `track` (in time order) nearest `t`.
pub fn nearest(track: &[TargetRow], t: f64) -> Option<TargetRow> {
    let k = track.partition_point(|r| r.t < t);
    let after = track.get(k);
    let before = k.checked_sub(1).and_then(|j| track.get(j));
    match (before, after) {
        (Some(b), Some(a)) => Some(if t - b.t <= a.t - t { *b } else { *a }),
        (b, a) => b.or(a).copied(),
    }
}
