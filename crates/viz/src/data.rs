//! A finished run read back from its files (the output contract):
//! `trace.csv` (or its packed form `trace.bin`), `target.csv`,
//! `events.csv` and `world.json`.

use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

use serde_json::Value;

use crate::VizError;

/// One robot at one sampled time.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub t: f64,
    pub squad: u32,
    pub id: u32,
    pub role: String,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
    pub v: f64,
    pub omega: f64,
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

/// All robots at one sampled time.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub t: f64,
    pub robots: Vec<Row>,
}

impl Frame {
    pub fn leader(&self, squad: u32) -> Option<&Row> {
        self.robots
            .iter()
            .find(|r| r.squad == squad && r.role == "leader")
    }
}

/// A target at one sampled time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetRow {
    pub t: f64,
    pub squad: u32,
    pub x: f64,
    pub y: f64,
    pub theta: f64,
}

/// One line of `events.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct EventRow {
    pub t: f64,
    pub squad: u32,
    pub id: Option<u32>,
    pub kind: String,
    pub detail: String,
}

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
    /// How far a value read back may be from the one computed, m (or
    /// m/s): 0 for `trace.csv` (shortest round-trip decimals), a few f32
    /// ulps of the largest coordinate for `trace.bin`.
    pub resolution: f64,
}

fn read(dir: &Path, name: &str) -> Result<String, VizError> {
    let p = dir.join(name);
    fs::read_to_string(&p).map_err(|e| VizError::Read(p.display().to_string(), e.to_string()))
}

struct Table<'a> {
    file: &'a str,
    cols: BTreeMap<&'a str, usize>,
}

impl<'a> Table<'a> {
    fn new(file: &'a str, header: &'a str) -> Table<'a> {
        Table {
            file,
            cols: header
                .split(',')
                .enumerate()
                .map(|(i, c)| (c.trim(), i))
                .collect(),
        }
    }

    fn get<'b>(&self, p: &[&'b str], name: &str, line: usize) -> Result<&'b str, VizError> {
        let i = self
            .cols
            .get(name)
            .ok_or_else(|| VizError::Format(format!("{}: no column {name}", self.file)))?;
        p.get(*i)
            .copied()
            .ok_or_else(|| VizError::Format(format!("{}:{line}: too few fields", self.file)))
    }

    fn num(&self, p: &[&str], name: &str, line: usize) -> Result<f64, VizError> {
        let s = self.get(p, name, line)?;
        s.parse().map_err(|_| {
            VizError::Format(format!(
                "{}:{line}: {name} = {s:?} is not a number",
                self.file
            ))
        })
    }

    /// An optional number: empty or missing column is `None`.
    fn opt(&self, p: &[&str], name: &str, line: usize) -> Result<Option<f64>, VizError> {
        match self.cols.get(name).and_then(|i| p.get(*i)) {
            None | Some(&"") => Ok(None),
            Some(_) => self.num(p, name, line).map(Some),
        }
    }

    fn pair(
        &self,
        p: &[&str],
        x: &str,
        y: &str,
        line: usize,
    ) -> Result<Option<(f64, f64)>, VizError> {
        Ok(self.opt(p, x, line)?.zip(self.opt(p, y, line)?))
    }
}

/// Adds `row` to the last frame if it shares its time, else to a new one.
fn push_row(frames: &mut Vec<Frame>, row: Row) {
    match frames.last_mut() {
        Some(f) if f.t == row.t => f.robots.push(row),
        _ => frames.push(Frame {
            t: row.t,
            robots: vec![row],
        }),
    }
}

fn parse_trace(text: &str) -> Result<Vec<Frame>, VizError> {
    let mut lines = text.lines();
    let head = lines
        .next()
        .ok_or_else(|| VizError::Format("trace.csv is empty".into()))?;
    let tb = Table::new("trace.csv", head);
    let mut frames: Vec<Frame> = Vec::new();
    for (k, line) in lines.enumerate() {
        let n = k + 2;
        let p: Vec<&str> = line.split(',').collect();
        let row = Row {
            t: tb.num(&p, "t", n)?,
            squad: tb.num(&p, "squad", n)? as u32,
            id: tb.num(&p, "id", n)? as u32,
            role: tb.get(&p, "role", n)?.to_string(),
            x: tb.num(&p, "x", n)?,
            y: tb.num(&p, "y", n)?,
            theta: tb.num(&p, "theta", n)?,
            v: tb.num(&p, "v", n)?,
            omega: tb.num(&p, "omega", n)?,
            formation: tb.get(&p, "formation", n)?.to_string(),
            scale: tb.opt(&p, "scale", n)?.unwrap_or(1.0),
            rotation: tb.opt(&p, "rotation", n)?.unwrap_or(0.0),
            slot: tb.pair(&p, "slot_x", "slot_y", n)?,
            goal: tb.pair(&p, "goal_x", "goal_y", n)?,
            xe: tb.opt(&p, "xe", n)?.unwrap_or(0.0),
            ye: tb.opt(&p, "ye", n)?.unwrap_or(0.0),
            thetae: tb.opt(&p, "thetae", n)?.unwrap_or(0.0),
            lyapunov: tb.opt(&p, "lyapunov", n)?.unwrap_or(0.0),
            gap: tb.pair(&p, "gap_x", "gap_y", n)?,
        };
        push_row(&mut frames, row);
    }
    Ok(frames)
}

/// `trace.bin`: `FMTRACE1`, a u32 header length, the JSON header (its
/// `columns`, `roles`, `formations`), then rows of t f64, squad u32, id
/// u32, role u8, formation u16 and one f32 per remaining column, NaN for
/// an empty value; little-endian.
fn parse_trace_bin(bytes: &[u8]) -> Result<Vec<Frame>, VizError> {
    let bad = |m: &str| VizError::Format(format!("trace.bin: {m}"));
    if bytes.len() < 12 || &bytes[..8] != b"FMTRACE1" {
        return Err(bad("not a formica binary trace (no FMTRACE1 magic)"));
    }
    let hlen = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let body_at = 12usize
        .checked_add(hlen)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| bad("header runs past the end of the file"))?;
    let header: Value =
        serde_json::from_slice(&bytes[12..body_at]).map_err(|e| bad(&format!("header: {e}")))?;
    if header["version"].as_u64() != Some(1) {
        return Err(bad(&format!("version {} (expected 1)", header["version"])));
    }
    let names = |key: &str| -> Vec<String> {
        header[key]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default()
    };
    let (columns, roles, formations) = (names("columns"), names("roles"), names("formations"));
    let fixed = ["t", "squad", "id", "role", "formation"];
    if columns.len() < fixed.len() || columns[..fixed.len()] != fixed {
        return Err(bad(
            "columns do not start with t, squad, id, role, formation",
        ));
    }
    let floats = &columns[fixed.len()..];
    let row_bytes = 19 + 4 * floats.len();
    if header["row_bytes"].as_u64() != Some(row_bytes as u64) {
        return Err(bad("row size does not match its columns"));
    }
    let body = &bytes[body_at..];
    if !body.len().is_multiple_of(row_bytes) {
        return Err(bad("ends in the middle of a row (an unfinished write?)"));
    }
    let col = |name: &str| floats.iter().position(|c| c == name);
    let at = |name: &str| col(name).map(|k| 19 + 4 * k);
    let (ix, iy, ith, iv, iw) = (at("x"), at("y"), at("theta"), at("v"), at("omega"));
    let (Some(ix), Some(iy), Some(ith), Some(iv), Some(iw)) = (ix, iy, ith, iv, iw) else {
        return Err(bad("no x, y, theta, v or omega column"));
    };
    // Byte offsets of the optional columns, looked up once.
    let opt_names = [
        "scale", "rotation", "slot_x", "slot_y", "goal_x", "goal_y", "xe", "ye", "thetae",
        "lyapunov", "gap_x", "gap_y",
    ];
    let offsets: Vec<Option<usize>> = opt_names.iter().map(|n| at(n)).collect();
    let mut frames: Vec<Frame> = Vec::new();
    for (n, r) in body.chunks_exact(row_bytes).enumerate() {
        let f32_at = |k: usize| f32::from_le_bytes(r[k..k + 4].try_into().unwrap()) as f64;
        let get = |name: &str| {
            let k = opt_names.iter().position(|m| *m == name)?;
            offsets[k].map(f32_at)
        };
        let or = |name: &str, d: f64| get(name).unwrap_or(d);
        let pair = |a: &str, b: &str| match (get(a), get(b)) {
            (Some(x), Some(y)) if x.is_finite() && y.is_finite() => Some((x, y)),
            _ => None,
        };
        let role = roles
            .get(r[16] as usize)
            .ok_or_else(|| bad(&format!("row {n}: role code {}", r[16])))?;
        let fcode = u16::from_le_bytes([r[17], r[18]]) as usize;
        let formation = formations
            .get(fcode)
            .ok_or_else(|| bad(&format!("row {n}: formation code {fcode}")))?;
        let row = Row {
            t: f64::from_le_bytes(r[0..8].try_into().unwrap()),
            squad: u32::from_le_bytes(r[8..12].try_into().unwrap()),
            id: u32::from_le_bytes(r[12..16].try_into().unwrap()),
            role: role.clone(),
            x: f32_at(ix),
            y: f32_at(iy),
            theta: f32_at(ith),
            v: f32_at(iv),
            omega: f32_at(iw),
            formation: formation.clone(),
            scale: or("scale", 1.0),
            rotation: or("rotation", 0.0),
            slot: pair("slot_x", "slot_y"),
            goal: pair("goal_x", "goal_y"),
            xe: or("xe", 0.0),
            ye: or("ye", 0.0),
            thetae: or("thetae", 0.0),
            lyapunov: or("lyapunov", 0.0),
            gap: pair("gap_x", "gap_y"),
        };
        push_row(&mut frames, row);
    }
    Ok(frames)
}

fn parse_targets(text: &str) -> Result<Vec<TargetRow>, VizError> {
    let mut lines = text.lines();
    let tb = Table::new("target.csv", lines.next().unwrap_or(""));
    lines
        .enumerate()
        .map(|(k, line)| {
            let p: Vec<&str> = line.split(',').collect();
            Ok(TargetRow {
                t: tb.num(&p, "t", k + 2)?,
                squad: tb.num(&p, "squad", k + 2)? as u32,
                x: tb.num(&p, "x", k + 2)?,
                y: tb.num(&p, "y", k + 2)?,
                theta: tb.num(&p, "theta", k + 2)?,
            })
        })
        .collect()
}

/// Splits one CSV line, honouring double quotes.
fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            '"' => quoted = !quoted,
            ',' if !quoted => out.push(std::mem::take(&mut cur)),
            c => cur.push(c),
        }
    }
    out.push(cur);
    out
}

fn parse_events(text: &str) -> Vec<EventRow> {
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let f = csv_fields(l);
            Some(EventRow {
                t: f.first()?.parse().ok()?,
                squad: f.get(1)?.parse().ok()?,
                id: f.get(2)?.parse().ok(),
                kind: f.get(3)?.clone(),
                detail: f.get(4).cloned().unwrap_or_default(),
            })
        })
        .collect()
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
        let world: Value = serde_json::from_str(&read(dir, "world.json")?)
            .map_err(|e| VizError::Format(format!("world.json: {e}")))?;
        let bin = dir.join("trace.bin");
        let (frames, name) = if bin.exists() {
            let bytes = fs::read(&bin)
                .map_err(|e| VizError::Read(bin.display().to_string(), e.to_string()))?;
            (parse_trace_bin(&bytes)?, "trace.bin")
        } else {
            (parse_trace(&read(dir, "trace.csv")?)?, "trace.csv")
        };
        if frames.is_empty() {
            return Err(VizError::Format(format!("{name} has no rows")));
        }
        let resolution = if name == "trace.bin" {
            let big = frames
                .iter()
                .flat_map(|f| &f.robots)
                .map(|r| r.x.abs().max(r.y.abs()).max(r.v.abs()))
                .filter(|m| m.is_finite())
                .fold(1.0, f64::max);
            8.0 * f32::EPSILON as f64 * big
        } else {
            0.0
        };
        Ok(RunData {
            obstacles: parse_obstacles(&world),
            world,
            frames,
            targets: parse_targets(&read(dir, "target.csv")?)?,
            events: parse_events(&read(dir, "events.csv")?),
            resolution,
        })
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

    /// The target of `squad` at the sample nearest `t`.
    pub fn target_at(&self, squad: u32, t: f64) -> Option<TargetRow> {
        self.targets
            .iter()
            .filter(|r| r.squad == squad)
            .min_by(|a, b| (a.t - t).abs().total_cmp(&(b.t - t).abs()))
            .copied()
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
        ((lo(&xs) - m, hi(&xs) + m), (lo(&ys) - m, hi(&ys) + m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoted_csv_fields_keep_their_commas() {
        assert_eq!(
            csv_fields(r#"1,0,2,slot_assigned,"slot 3 (range 2, bearing 150)""#)[4],
            "slot 3 (range 2, bearing 150)"
        );
        assert_eq!(
            csv_fields(r#"a,"say ""hi""",b"#),
            vec!["a", "say \"hi\"", "b"]
        );
    }

    #[test]
    fn trace_rows_group_into_frames() {
        let text = "t,squad,id,role,x,y,theta,v,omega,formation,slot_x,slot_y\n0,0,0,leader,0,0,0,0,0,triangle,,\n0,0,1,follower,1,0,0,0,0,triangle,0.5,0.5\n0.05,0,0,leader,0.1,0,0,0,0,triangle,,\n";
        let f = parse_trace(text).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!(f[0].robots.len(), 2);
        assert_eq!(f[0].robots[1].slot, Some((0.5, 0.5)));
        assert_eq!(f[0].robots[0].slot, None);
        assert!(parse_trace("t,x\n0,zz\n").is_err());
    }
}
