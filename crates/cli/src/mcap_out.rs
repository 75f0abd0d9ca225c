//! `run.mcap`: a finished run as a Foxglove MCAP log (JSON encoding,
//! chunks compressed with LZ4).
//!
//! Topics:
//! - `/scene` (`foxglove.SceneUpdate`): obstacles, each robot its own
//!   entity `robot/<id>` (blue leader, green followers, black lost; its
//!   slot; a leader's rays as it read them, re-cast from the obstacles
//!   only in a run with no `scans.csv`), the target, as a 3D scene;
//! - `/robots/<id>/pose` (`foxglove.PoseInFrame`): each robot's pose;
//! - `/tf` (`foxglove.FrameTransform`): `world` -> `robot_<id>`, each
//!   robot at each sample;
//! - `/robots/<id>/scan` (`foxglove.LaserScan`, frame `robot_<id>`): what
//!   each leader read, from `scans.csv` (a miss at the sensor's range);
//! - `/events` (`foxglove.Log`): the run's events (elections, crossings,
//!   switches, faults, the catch) as log lines;
//! - `/metrics` (`formica.Metrics`): range to the target, RMS formation
//!   error, and V of every robot, as plottable numbers.
//!
//! The Foxglove types carry Foxglove's own JSON Schemas (`foxglove/`).
//!
//! Made from the run's files alone, like the pictures.

use formica_core::simulation::Role;
use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{anyhow, Context, Result};
use formica_core::robot::Pose;
use formica_core::sensing::{Beam, RangeSensor};
use formica_core::world::World;
use formica_scenario::output::ScanRow;
use formica_viz::data::{Frame, RunData, Shape};
use mcap::records::MessageHeader;
use serde_json::{json, Value};

/// At most this many scene frames a second of simulated time.
const SCENE_HZ: f64 = 10.0;

fn stamp(t: f64) -> Value {
    let ns = (t * 1e9).round() as u64;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn quat(theta: f64) -> Value {
    json!({"x": 0.0, "y": 0.0, "z": (theta / 2.0).sin(), "w": (theta / 2.0).cos()})
}

fn pose(x: f64, y: f64, z: f64, theta: f64) -> Value {
    json!({"position": {"x": x, "y": y, "z": z}, "orientation": quat(theta)})
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

fn entity(t: f64, id: &str) -> serde_json::Map<String, Value> {
    let mut e = serde_json::Map::new();
    e.insert("timestamp".into(), stamp(t));
    e.insert("frame_id".into(), json!("world"));
    e.insert("id".into(), json!(id));
    e.insert("lifetime".into(), json!({"sec": 0, "nsec": 0}));
    e.insert("frame_locked".into(), json!(false));
    e.insert("metadata".into(), json!([]));
    for k in [
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ] {
        e.insert(k.into(), json!([]));
    }
    e
}

fn line(points: Vec<(f64, f64)>, c: Value, thickness: f64, closed: bool) -> Value {
    json!({
        "type": if closed { 1 } else { 0 },
        "pose": pose(0.0, 0.0, 0.0, 0.0),
        "thickness": thickness,
        "scale_invariant": false,
        "points": points.iter().map(|p| json!({"x": p.0, "y": p.1, "z": 0.0})).collect::<Vec<_>>(),
        "color": c,
        "colors": [],
        "indices": [],
    })
}

fn obstacles_entity(data: &RunData) -> Value {
    let mut e = entity(0.0, "obstacles");
    let grey = color(0.45, 0.45, 0.45, 1.0);
    let mut cylinders = Vec::new();
    let mut lines = Vec::new();
    for o in &data.obstacles {
        match o {
            Shape::Circle { center, radius } => cylinders.push(json!({
                "pose": pose(center.0, center.1, 0.25, 0.0),
                "size": {"x": 2.0 * radius, "y": 2.0 * radius, "z": 0.5},
                "bottom_scale": 1.0, "top_scale": 1.0, "color": grey,
            })),
            Shape::Polygon(p) => lines.push(line(p.clone(), grey.clone(), 0.08, true)),
            Shape::Segment(a, b) => lines.push(line(vec![*a, *b], grey.clone(), 0.08, false)),
        }
    }
    e.insert("cylinders".into(), json!(cylinders));
    e.insert("lines".into(), json!(lines));
    Value::Object(e)
}

/// Each robot its own entity (so that each can be shown or hidden), and
/// each squad's target (`target`, `target_1`, ...).
/// `(world, sensor)`: what a leader's rays are re-cast with in a run
/// that recorded no scans.
fn robot_entities(
    data: &RunData,
    f: &Frame,
    (world, sensor): (&World, &RangeSensor),
    beams: &mut Vec<Beam>,
) -> Vec<Value> {
    let r = data.robot_radius();
    let mut out = Vec::new();
    for row in &f.robots {
        let mut e = entity(f.t, &format!("robot/{}", row.id));
        let c = match row.role {
            Role::Leader => color(0.12, 0.31, 0.86, 1.0),
            Role::Follower => color(0.08, 0.59, 0.16, 1.0),
            Role::Lost => color(0.0, 0.0, 0.0, 1.0),
        };
        let mut spheres = vec![
            json!({"pose": pose(row.x, row.y, r, row.theta), "size": {"x": 2.0 * r, "y": 2.0 * r, "z": 2.0 * r}, "color": c}),
        ];
        let arrows = vec![
            json!({"pose": pose(row.x, row.y, 2.0 * r, row.theta), "shaft_length": 2.0 * r, "shaft_diameter": r / 3.0, "head_length": r, "head_diameter": r, "color": color(0.0, 0.0, 0.0, 1.0)}),
        ];
        if let Some(g) = row.goal {
            spheres.push(json!({"pose": pose(g.0, g.1, 0.02, 0.0), "size": {"x": r, "y": r, "z": 0.04}, "color": color(0.08, 0.59, 0.16, 0.4)}));
        }
        let mut lines = Vec::new();
        if row.role == Role::Leader {
            let at = (row.id, f.t, Pose::new(row.x, row.y, row.theta));
            data.rays(at, world, sensor, beams);
            for b in beams.iter().step_by(3) {
                let a = row.theta + b.bearing;
                let alpha = if b.obstacle.is_some() { 0.6 } else { 0.15 };
                lines.push(line(
                    vec![
                        (row.x, row.y),
                        (row.x + b.distance * a.cos(), row.y + b.distance * a.sin()),
                    ],
                    color(1.0, 0.55, 0.0, alpha),
                    0.01,
                    false,
                ));
            }
        }
        let text = json!({"pose": pose(row.x + r, row.y + r, 3.0 * r, 0.0), "billboard": true, "font_size": 14.0, "scale_invariant": true, "color": color(0.1, 0.1, 0.1, 1.0), "text": row.id.to_string()});
        e.insert("spheres".into(), json!(spheres));
        e.insert("arrows".into(), json!(arrows));
        e.insert("lines".into(), json!(lines));
        e.insert("texts".into(), json!([text]));
        out.push(Value::Object(e));
    }
    for (s, t) in data.targets_at(f.t) {
        // Squad 0's is "target"; each other squad's "target_<squad>".
        let id = if s == 0 {
            "target".to_string()
        } else {
            format!("target_{s}")
        };
        let mut e = entity(f.t, &id);
        e.insert("spheres".into(), json!([{"pose": pose(t.x, t.y, r, t.theta), "size": {"x": 2.0 * r, "y": 2.0 * r, "z": 2.0 * r}, "color": color(0.86, 0.12, 0.12, 1.0)}]));
        out.push(Value::Object(e));
    }
    out
}

/// An event as a `foxglove.Log` line: faults and stalls as warnings.
fn log(t: f64, kind: &str, detail: &str) -> Value {
    let level = if kind.contains("lost")
        || kind.contains("fault")
        || kind.contains("stall")
        || kind.contains("unreachable")
    {
        3
    } else {
        2
    };
    let message = if detail.is_empty() {
        kind.to_string()
    } else {
        format!("{kind}: {detail}")
    };
    json!({"timestamp": stamp(t), "level": level, "message": message, "name": "formica", "file": "", "line": 0})
}

/// The JSON Schema of `formica.Metrics`.
const METRICS_SCHEMA: &str = r#"{"type":"object","properties":{"t":{"type":"number"},"range_to_target":{"type":"number"},"formation_rms_error":{"type":"number"},"lyapunov":{"type":"object","additionalProperties":{"type":"number"}}}}"#;

/// Foxglove's own JSON Schemas of its types (`foxglove/README.md`).
const SCENE_SCHEMA: &str = include_str!("foxglove/SceneUpdate.json");
const POSE_SCHEMA: &str = include_str!("foxglove/PoseInFrame.json");
const LOG_SCHEMA: &str = include_str!("foxglove/Log.json");
const TF_SCHEMA: &str = include_str!("foxglove/FrameTransform.json");
const SCAN_SCHEMA: &str = include_str!("foxglove/LaserScan.json");

/// A leader's scan as a `foxglove.LaserScan` in its own frame.
fn laser_scan(t: f64, id: u32, sensor: &RangeSensor, read: &[ScanRow]) -> Value {
    let ranges: Vec<f64> = read.iter().map(|r| r.distance).collect();
    let (a, b) = (
        sensor.bearing(0),
        sensor.bearing(sensor.rays.saturating_sub(1)),
    );
    json!({"timestamp": stamp(t), "frame_id": format!("robot_{id}"), "pose": pose(0.0, 0.0, 0.0, 0.0), "start_angle": a, "end_angle": b, "ranges": ranges, "intensities": []})
}

/// Writes `run.mcap` in `dir` from the run's files.
pub fn export(dir: &Path) -> Result<std::path::PathBuf> {
    let data = RunData::read(dir).map_err(|e| anyhow!("{e}"))?;
    let tmp = dir.join("run.tmp.mcap");
    let file = std::io::BufWriter::new(
        std::fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?,
    );
    // Chunks compressed with LZ4 (the JSON shrinks several times over;
    // Foxglove, the `mcap` CLI and the Python reader read it).
    let mut w = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .create(file)?;
    let none = BTreeMap::new();
    let scene_schema = w.add_schema(
        "foxglove.SceneUpdate",
        "jsonschema",
        SCENE_SCHEMA.as_bytes(),
    )?;
    let pose_schema = w.add_schema("foxglove.PoseInFrame", "jsonschema", POSE_SCHEMA.as_bytes())?;
    let metrics_schema =
        w.add_schema("formica.Metrics", "jsonschema", METRICS_SCHEMA.as_bytes())?;
    let log_schema = w.add_schema("foxglove.Log", "jsonschema", LOG_SCHEMA.as_bytes())?;
    let tf_schema = w.add_schema(
        "foxglove.FrameTransform",
        "jsonschema",
        TF_SCHEMA.as_bytes(),
    )?;
    let scan_schema = w.add_schema("foxglove.LaserScan", "jsonschema", SCAN_SCHEMA.as_bytes())?;
    let scene = w.add_channel(scene_schema, "/scene", "json", &none)?;
    let metrics = w.add_channel(metrics_schema, "/metrics", "json", &none)?;
    let events = w.add_channel(log_schema, "/events", "json", &none)?;
    let tf = w.add_channel(tf_schema, "/tf", "json", &none)?;
    let mut pose_channels = BTreeMap::new();
    let mut scan_channels = BTreeMap::new();
    for id in data.ids() {
        pose_channels.insert(
            id,
            w.add_channel(pose_schema, &format!("/robots/{id}/pose"), "json", &none)?,
        );
        if data.scans.iter().any(|r| r.id == id) {
            let topic = format!("/robots/{id}/scan");
            scan_channels.insert(id, w.add_channel(scan_schema, &topic, "json", &none)?);
        }
    }
    let world = formica_viz::anim::world_of(&data);
    let sensor = formica_viz::anim::sensor_of(&data);
    let mut seq = 0u32;
    let mut put = |w: &mut mcap::Writer<_>, channel_id: u16, t: f64, msg: &Value| -> Result<()> {
        let ns = (t * 1e9).round() as u64;
        seq += 1;
        w.write_to_known_channel(
            &MessageHeader {
                channel_id,
                sequence: seq,
                log_time: ns,
                publish_time: ns,
            },
            msg.to_string().as_bytes(),
        )?;
        Ok(())
    };
    let mut beams = Vec::new();
    let mut last_tick = i64::MIN;
    let errors = formica_viz::plots::formation_error_series(&data);
    let mut next_event = 0;
    for f in &data.frames {
        while let Some(e) = data.events.get(next_event).filter(|e| e.t <= f.t + 1e-9) {
            put(&mut w, events, e.t, &log(e.t, &e.kind, &e.detail))?;
            next_event += 1;
        }
        for row in &f.robots {
            let msg = json!({"timestamp": stamp(f.t), "frame_id": "world", "pose": pose(row.x, row.y, 0.0, row.theta)});
            put(&mut w, pose_channels[&row.id], f.t, &msg)?;
            let q = quat(row.theta);
            let msg = json!({"timestamp": stamp(f.t), "parent_frame_id": "world", "child_frame_id": format!("robot_{}", row.id), "translation": {"x": row.x, "y": row.y, "z": 0.0}, "rotation": q});
            put(&mut w, tf, f.t, &msg)?;
            let read = data.scan_of(row.id, f.t);
            if !read.is_empty() {
                let msg = laser_scan(f.t, row.id, &sensor, read);
                put(&mut w, scan_channels[&row.id], f.t, &msg)?;
            }
        }
        let lead = f.leader(0);
        let range = lead
            .zip(data.target_at(0, f.t))
            .map(|(l, t)| (l.x - t.x).hypot(l.y - t.y));
        let rms = errors.iter().find(|e| e.0 == f.t).map(|e| e.1);
        let v: serde_json::Map<String, Value> = f
            .robots
            .iter()
            .map(|r| (r.id.to_string(), json!(r.lyapunov)))
            .collect();
        put(
            &mut w,
            metrics,
            f.t,
            &json!({"t": f.t, "range_to_target": range, "formation_rms_error": rms, "lyapunov": v}),
        )?;
        // Tick by tick of 1/SCENE_HZ s, robust to rounding in t.
        let tick = (f.t * SCENE_HZ + 1e-6).floor() as i64;
        if tick > last_tick {
            last_tick = tick;
            let mut entities = vec![obstacles_entity(&data)];
            let rays = (&world, &sensor);
            entities.extend(robot_entities(&data, f, rays, &mut beams));
            put(
                &mut w,
                scene,
                f.t,
                &json!({"deletions": [], "entities": entities}),
            )?;
        }
    }
    for e in &data.events[next_event..] {
        put(&mut w, events, e.t, &log(e.t, &e.kind, &e.detail))?;
    }
    w.finish()?;
    drop(w);
    let out = dir.join("run.mcap");
    std::fs::rename(&tmp, &out).with_context(|| format!("cannot rename {}", tmp.display()))?;
    Ok(out)
}
