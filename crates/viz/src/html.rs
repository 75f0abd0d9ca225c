//! `viewer.html`: one self-contained file (no server, no network) that
//! replays the run on a canvas: play/pause, a time slider, speed, zoom and
//! pan, toggles for trails, slots, sensor rays and gap points, and a click
//! on a robot shows its role, formation, slot error and V.
//!
//! The trace is embedded as JSON. Big runs are decimated in time (at most
//! [`MAX_FRAMES`] frames) and numbers rounded to the millimetre; the CSV
//! keeps full fidelity.

use std::collections::BTreeMap;
use std::path::Path;

use serde_json::{json, Value};

use crate::data::{nearest, RunData};
use crate::{finish, tmp_path, VizError};

/// Most frames embedded in the viewer.
pub const MAX_FRAMES: usize = 3000;

const TEMPLATE: &str = include_str!("viewer.html");

fn q(x: f64) -> Value {
    if x.is_finite() {
        json!((x * 1000.0).round() / 1000.0)
    } else {
        Value::Null
    }
}

fn qo(x: Option<f64>) -> Value {
    x.map_or(Value::Null, q)
}

fn index_of(names: &mut Vec<String>, name: &str) -> usize {
    match names.iter().position(|n| n == name) {
        Some(i) => i,
        None => {
            names.push(name.to_string());
            names.len() - 1
        }
    }
}

/// The JSON the viewer reads.
pub fn viewer_data(data: &RunData) -> Value {
    let n = data.frames.len();
    let step = n.div_ceil(MAX_FRAMES).max(1);
    let picked: Vec<usize> = (0..n)
        .step_by(step)
        .chain(std::iter::once(n - 1))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let roles = formica_scenario::output::BIN_ROLES;
    let mut forms: Vec<String> = Vec::new();
    let ids = data.ids();
    let mut robots: BTreeMap<String, BTreeMap<&str, Vec<Value>>> = BTreeMap::new();
    let (mut gx, mut gy, mut ts) = (vec![], vec![], vec![]);
    // Every squad's target: x, y and heading at each frame picked.
    let tracks = data.target_tracks();
    let mut targets = vec![[vec![], vec![], vec![]]; tracks.len()];
    // Each robot's estimate at each recorded time, if it localized.
    let estimates: std::collections::HashMap<(u32, u64), _> = (data.estimates.iter())
        .map(|e| ((e.id, e.t.to_bits()), e))
        .collect();
    let scans = Scans::of(data, picked.len());
    for (pk, &fi) in picked.iter().enumerate() {
        let f = &data.frames[fi];
        ts.push(q(f.t));
        for ((_, track), [tx, ty, tth]) in tracks.iter().zip(&mut targets) {
            let t = nearest(track, f.t);
            tx.push(qo(t.map(|t| t.x)));
            ty.push(qo(t.map(|t| t.y)));
            tth.push(qo(t.map(|t| t.theta)));
        }
        let gap = f.leader(0).and_then(|l| l.gap);
        gx.push(qo(gap.map(|g| g.0)));
        gy.push(qo(gap.map(|g| g.1)));
        for id in &ids {
            let r = f.robots.iter().find(|r| r.id == *id);
            let role = r.map(|r| formica_scenario::output::role_code(r.role) as usize);
            let form = r.map(|r| index_of(&mut forms, &r.formation));
            let e = robots.entry(id.to_string()).or_default();
            e.entry("x").or_default().push(qo(r.map(|r| r.x)));
            e.entry("y").or_default().push(qo(r.map(|r| r.y)));
            e.entry("th").or_default().push(qo(r.map(|r| r.theta)));
            e.entry("role")
                .or_default()
                .push(role.map_or(Value::Null, |i| json!(i)));
            e.entry("form")
                .or_default()
                .push(form.map_or(Value::Null, |i| json!(i)));
            e.entry("gx")
                .or_default()
                .push(qo(r.and_then(|r| r.goal.map(|g| g.0))));
            e.entry("gy")
                .or_default()
                .push(qo(r.and_then(|r| r.goal.map(|g| g.1))));
            e.entry("V")
                .or_default()
                .push(r.map_or(Value::Null, |r| json!(r.lyapunov)));
            if scans.any {
                let read = scans.at(data, *id, f.t, pk);
                e.entry("scan").or_default().push(read);
            }
            if !estimates.is_empty() {
                let est = estimates.get(&(*id, f.t.to_bits()));
                e.entry("ex").or_default().push(qo(est.map(|x| x.est_x)));
                e.entry("ey").or_default().push(qo(est.map(|x| x.est_y)));
                let sd = est.map(|x| x.est_sd_x.max(x.est_sd_y));
                e.entry("esd").or_default().push(qo(sd));
            }
        }
    }
    let ((x0, x1), (y0, y1)) = data.bounds();
    let sensor = &data.world["sensor"];
    json!({
        "scenario": data.world["scenario"],
        "seed": data.world["seed"],
        "radius": data.robot_radius(),
        "trail_s": 6.0,
        "sensor": {"rays": sensor["rays"].as_u64().unwrap_or(91), "fov": sensor["fov"].as_f64().unwrap_or(std::f64::consts::PI), "range": sensor["range"].as_f64().unwrap_or(5.0)},
        "scan_stride": scans.stride,
        "obstacles": data.world["obstacles"],
        "bounds": [x0, y0, x1, y1],
        "ids": ids,
        "roles": roles,
        "forms": forms,
        "t": ts,
        "robots": robots,
        "targets": targets,
        "gap": {"x": gx, "y": gy},
        "events": data.events.iter().map(|e| json!([e.t, e.kind, e.detail])).collect::<Vec<_>>(),
    })
}

/// The leaders' scans as the viewer draws them: every `stride`-th ray
/// (the viewer draws about 45 of a fan), at every `every`-th frame it
/// picked (so that the page holds about [`SCAN_VALUES`] numbers).
struct Scans {
    any: bool,
    stride: usize,
    every: usize,
}

/// The most scan distances a viewer page holds.
const SCAN_VALUES: usize = 400_000;

impl Scans {
    fn of(data: &RunData, frames: usize) -> Scans {
        let rays = data.world["sensor"]["rays"].as_u64().unwrap_or(91) as usize;
        let stride = (rays / 45).max(1);
        let leaders = (data.scans.iter().map(|r| r.id))
            .collect::<std::collections::BTreeSet<_>>()
            .len();
        let values = frames * leaders * rays.div_ceil(stride);
        Scans {
            any: !data.scans.is_empty(),
            stride,
            every: values.div_ceil(SCAN_VALUES).max(1),
        }
    }

    /// Robot `id`'s scan at time `t` (the `k`-th frame picked), as the
    /// viewer reads it: the distances (centimetres), a miss as null; null
    /// when it has none.
    fn at(&self, data: &RunData, id: u32, t: f64, k: usize) -> Value {
        let read = data.scan_of(id, t);
        if !k.is_multiple_of(self.every) || read.is_empty() {
            return Value::Null;
        }
        (read.iter().step_by(self.stride))
            .map(|r| r.obstacle.map(|_| (r.distance * 100.0).round() / 100.0))
            .collect()
    }
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// The viewer page for `data`.
pub fn viewer_page(data: &RunData) -> String {
    // `</` would end the script element early.
    let json = viewer_data(data).to_string().replace("</", "<\\/");
    let title = html_escape(data.world["scenario"].as_str().unwrap_or("run"));
    TEMPLATE
        .replacen("__TITLE__", &title, 1)
        .replacen("__DATA__", &json, 1)
}

/// Writes `viewer.html`.
pub fn viewer(data: &RunData, dir: &Path) -> Result<(), VizError> {
    let path = tmp_path(dir, "viewer.html");
    std::fs::write(&path, viewer_page(data))
        .map_err(|e| VizError::Write(path.display().to_string(), e.to_string()))?;
    finish(dir, "viewer.html")
}
