//! `formica export RUN --ros2 DIR`: a finished run as a ROS 2 bag
//! (rosbag2, MCAP storage, CDR serialisation) that `ros2 bag play` replays:
//! `DIR/metadata.yaml` and `DIR/<run>_0.mcap`, whose schemas are the ROS 2
//! message definitions (`ros2msg`, Humble's and later's layouts).
//!
//! Topics:
//! - `/robots/<id>/pose` (`geometry_msgs/msg/PoseStamped`, frame `world`);
//! - `/robots/<id>/scan` (`sensor_msgs/msg/LaserScan`, frame `robot_<id>`):
//!   each leader's recorded scan (`scans.csv`);
//! - `/tf` (`tf2_msgs/msg/TFMessage`): `world` -> `robot_<id>`, every robot
//!   at every sample;
//! - `/markers` (`visualization_msgs/msg/MarkerArray`, 10 Hz): obstacles,
//!   robots coloured by role with their ids, the target.
//!
//! Made from the run's files alone, like `run.mcap`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context, Result};
use formica_core::simulation::Role;
use formica_viz::data::{Frame, RunData, Shape};
use mcap::records::MessageHeader;

use crate::BadInput;

/// At most this many marker arrays a second of simulated time.
const MARKER_HZ: f64 = 10.0;

/// Little-endian CDR (XCDR1, as ROS 2 writes it): a 4-byte encapsulation
/// header, then each primitive aligned to its size from the header's end.
struct Cdr(Vec<u8>);

impl Cdr {
    fn new() -> Cdr {
        Cdr(vec![0, 1, 0, 0])
    }
    fn align(&mut self, n: usize) {
        while !(self.0.len() - 4).is_multiple_of(n) {
            self.0.push(0);
        }
    }
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    /// A primitive of `N` bytes, aligned to its size.
    fn prim<const N: usize>(&mut self, bytes: [u8; N]) {
        self.align(N);
        self.0.extend_from_slice(&bytes);
    }
    fn i32(&mut self, v: i32) {
        self.prim(v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.prim(v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.prim(v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.prim(v.to_le_bytes());
    }
    /// A string: its length with the terminating NUL, bytes, NUL.
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    /// A sequence's length (its elements follow).
    fn len(&mut self, n: usize) {
        self.u32(n as u32);
    }

    /// `std_msgs/Header` at `t` s in `frame`.
    fn header(&mut self, t: f64, frame: &str) {
        let ns = (t * 1e9).round() as i64;
        self.i32((ns.div_euclid(1_000_000_000)) as i32);
        self.u32(ns.rem_euclid(1_000_000_000) as u32);
        self.string(frame);
    }
    fn xyz(&mut self, x: f64, y: f64, z: f64) {
        self.f64(x);
        self.f64(y);
        self.f64(z);
    }
    /// `geometry_msgs/Quaternion` of a turn `theta` about z.
    fn yaw(&mut self, theta: f64) {
        let (s, c) = (theta / 2.0).sin_cos();
        self.xyz(0.0, 0.0, s);
        self.f64(c);
    }
    fn rgba(&mut self, [r, g, b, a]: [f32; 4]) {
        for v in [r, g, b, a] {
            self.f32(v);
        }
    }
}

/// The message definitions, one a type, as `ros2msg` schemas give them.
const DEFS: [(&str, &str); 16] = [
    ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec"),
    ("builtin_interfaces/Duration", "int32 sec\nuint32 nanosec"),
    ("std_msgs/Header", "builtin_interfaces/Time stamp\nstring frame_id"),
    ("std_msgs/ColorRGBA", "float32 r\nfloat32 g\nfloat32 b\nfloat32 a"),
    ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z"),
    ("geometry_msgs/Quaternion", "float64 x\nfloat64 y\nfloat64 z\nfloat64 w"),
    ("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation"),
    ("geometry_msgs/PoseStamped", "std_msgs/Header header\ngeometry_msgs/Pose pose"),
    ("geometry_msgs/Transform", "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation"),
    ("geometry_msgs/TransformStamped", "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform"),
    ("tf2_msgs/TFMessage", "geometry_msgs/TransformStamped[] transforms"),
    ("sensor_msgs/LaserScan", "std_msgs/Header header\nfloat32 angle_min\nfloat32 angle_max\nfloat32 angle_increment\nfloat32 time_increment\nfloat32 scan_time\nfloat32 range_min\nfloat32 range_max\nfloat32[] ranges\nfloat32[] intensities"),
    ("sensor_msgs/CompressedImage", "std_msgs/Header header\nstring format\nuint8[] data"),
    ("visualization_msgs/Marker", "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nvisualization_msgs/UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nvisualization_msgs/MeshFile mesh_file\nbool mesh_use_embedded_materials"),
    ("visualization_msgs/MarkerArray", "visualization_msgs/Marker[] markers"),
];

/// The definitions the Marker needs that [`DEFS`] names last.
const MARKER_EXTRA: [(&str, &str); 2] = [
    ("visualization_msgs/UVCoordinate", "float32 u\nfloat32 v"),
    (
        "visualization_msgs/MeshFile",
        "string filename\nuint8[] data",
    ),
];

fn def(name: &str) -> &'static str {
    DEFS.iter()
        .chain(&MARKER_EXTRA)
        .find(|d| d.0 == name)
        .map_or("", |d| d.1)
}

/// The `ros2msg` schema of `name` (`pkg/Type`): its definition, then each
/// type it uses, depth first, once, after a separator line.
fn schema(name: &str) -> String {
    fn deps(name: &str, out: &mut Vec<&'static str>) {
        for line in def(name).lines() {
            let ty = line.split_whitespace().next().unwrap_or("");
            let ty = ty.trim_end_matches("[]");
            if ty.contains('/') {
                if let Some(d) = DEFS.iter().chain(&MARKER_EXTRA).find(|d| d.0 == ty) {
                    if !out.contains(&d.0) {
                        out.push(d.0);
                        deps(d.0, out);
                    }
                }
            }
        }
    }
    let mut used = Vec::new();
    deps(name, &mut used);
    let mut s = def(name).to_string();
    for d in used {
        s.push_str("\n================================================================================\nMSG: ");
        s.push_str(d);
        s.push('\n');
        s.push_str(def(d));
    }
    s
}

/// A topic of the bag and how many messages it got.
struct Topic {
    name: String,
    ty: &'static str,
    channel: u16,
    count: u64,
}

/// The bag's MCAP file as it is written: its topics, their schemas.
struct Bag<W: std::io::Write + std::io::Seek> {
    w: mcap::Writer<W>,
    topics: Vec<Topic>,
    schemas: BTreeMap<&'static str, u16>,
    seq: u32,
}

impl<W: std::io::Write + std::io::Seek> Bag<W> {
    /// A topic `name` of type `ty` (`pkg/Type`), its schema written once:
    /// its index.
    fn add(&mut self, name: String, ty: &'static str) -> Result<usize> {
        let sid = match self.schemas.get(ty) {
            Some(&s) => s,
            None => {
                let full = ty.replacen('/', "/msg/", 1);
                let s = self.w.add_schema(&full, "ros2msg", schema(ty).as_bytes())?;
                self.schemas.insert(ty, s);
                s
            }
        };
        let channel = self.w.add_channel(sid, &name, "cdr", &BTreeMap::new())?;
        self.topics.push(Topic {
            name,
            ty,
            channel,
            count: 0,
        });
        Ok(self.topics.len() - 1)
    }

    /// Message `msg` on topic `k` at `t` s.
    fn put(&mut self, k: usize, t: f64, msg: Cdr) -> Result<()> {
        let ns = (t * 1e9).round() as u64;
        self.seq += 1;
        let topic = &mut self.topics[k];
        topic.count += 1;
        let header = MessageHeader {
            channel_id: topic.channel,
            sequence: self.seq,
            log_time: ns,
            publish_time: ns,
        };
        self.w.write_to_known_channel(&header, &msg.0)?;
        Ok(())
    }
}

/// The bag's MCAP file named after the scenario, as far as its name is
/// made of letters, digits, '-' and '_' (world.json is the run's, not
/// trusted).
fn file_stem(data: &RunData) -> String {
    let name = data.world["scenario"].as_str().unwrap_or("run");
    let keep = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    (name.chars().map(|c| if keep(c) { c } else { '_' }))
        .take(64)
        .collect()
}

/// Writes the bag of the run in `run` into `out`; the MCAP file's path.
pub fn export(run: &Path, out: &Path) -> Result<PathBuf> {
    prepare(out)?;
    let data = RunData::read(run).map_err(|e| anyhow!("{e}"))?;
    let stem = file_stem(&data);
    let file_name = format!("{stem}_0.mcap");
    let tmp = out.join(format!("{stem}_0.tmp.mcap"));
    let file = std::io::BufWriter::new(
        std::fs::File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?,
    );
    let w = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(Some(mcap::Compression::Lz4))
        .create(file)?;
    let mut bag = Bag {
        w,
        topics: Vec::new(),
        schemas: BTreeMap::new(),
        seq: 0,
    };
    let tf = bag.add("/tf".into(), "tf2_msgs/TFMessage")?;
    let markers = bag.add("/markers".into(), "visualization_msgs/MarkerArray")?;
    let (mut poses, mut scans) = (BTreeMap::new(), BTreeMap::new());
    for id in data.ids() {
        let pose = bag.add(format!("/robots/{id}/pose"), "geometry_msgs/PoseStamped")?;
        poses.insert(id, pose);
        if data.scans.iter().any(|r| r.id == id) {
            let scan = bag.add(format!("/robots/{id}/scan"), "sensor_msgs/LaserScan")?;
            scans.insert(id, scan);
        }
    }
    let sensor = formica_viz::anim::sensor_of(&data);
    let mut last_tick = i64::MIN;
    for f in &data.frames {
        for row in &f.robots {
            let mut m = Cdr::new();
            m.header(f.t, "world");
            m.xyz(row.x, row.y, 0.0);
            m.yaw(row.theta);
            bag.put(poses[&row.id], f.t, m)?;
            let read = data.scan_of(row.id, f.t);
            if let (false, Some(&k)) = (read.is_empty(), scans.get(&row.id)) {
                let ranges: Vec<f64> = read.iter().map(|r| r.distance).collect();
                bag.put(k, f.t, laser_scan(f.t, row.id, &sensor, &ranges))?;
            }
        }
        bag.put(tf, f.t, transforms(f))?;
        let tick = (f.t * MARKER_HZ + 1e-6).floor() as i64;
        if tick > last_tick {
            last_tick = tick;
            bag.put(markers, f.t, marker_array(&data, f))?;
        }
    }
    bag.w.finish()?;
    let topics = bag.topics;
    drop(bag.w);
    let mcap_path = out.join(&file_name);
    std::fs::rename(&tmp, &mcap_path)
        .with_context(|| format!("cannot rename {}", tmp.display()))?;
    let end = data.frames.last().map_or(0.0, |f| f.t);
    let yaml = metadata(&file_name, end, &topics);
    let meta = out.join("metadata.yaml");
    let tmp = out.join("metadata.tmp.yaml");
    std::fs::write(&tmp, yaml).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, &meta).with_context(|| format!("cannot rename {}", tmp.display()))?;
    Ok(mcap_path)
}

/// `out` made ready for a bag: created, or a bag folder written before
/// (its files removed), never a folder holding anything else.
fn prepare(out: &Path) -> Result<()> {
    if out.is_file() {
        return Err(BadInput(format!("--ros2 {}: a file, not a folder", out.display())).into());
    }
    if out.is_dir() {
        let entries: Vec<PathBuf> = std::fs::read_dir(out)
            .with_context(|| format!("cannot read {}", out.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        let ours = |p: &Path| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            n == "metadata.yaml" || n.ends_with(".mcap") || n.ends_with(".tmp.yaml")
        };
        if !entries.is_empty() && !entries.iter().any(|p| p.ends_with("metadata.yaml")) {
            return Err(BadInput(format!(
                "--ros2 {}: a folder that holds something other than a bag; give a new one",
                out.display()
            ))
            .into());
        }
        if let Some(other) = entries.iter().find(|p| !ours(p)) {
            return Err(BadInput(format!(
                "--ros2 {}: holds {}, not only a bag's files",
                out.display(),
                other.display()
            ))
            .into());
        }
        // Metadata first: a folder without it is not a bag.
        for p in entries
            .iter()
            .filter(|p| p.ends_with("metadata.yaml"))
            .chain(&entries)
        {
            if p.exists() {
                std::fs::remove_file(p)
                    .with_context(|| format!("cannot remove {}", p.display()))?;
            }
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))
}

/// A leader's scan in its own frame.
fn laser_scan(t: f64, id: u32, sensor: &formica_core::sensing::RangeSensor, ranges: &[f64]) -> Cdr {
    let mut m = Cdr::new();
    m.header(t, &format!("robot_{id}"));
    let n = sensor.rays.max(1);
    m.f32(sensor.bearing(0) as f32);
    m.f32(sensor.bearing(n - 1) as f32);
    let step = if n > 1 {
        sensor.bearing(1) - sensor.bearing(0)
    } else {
        0.0
    };
    m.f32(step as f32);
    m.f32(0.0); // time_increment: every ray at once
    m.f32(0.0); // scan_time
    m.f32(0.0); // range_min
    m.f32(sensor.max_range as f32);
    m.len(ranges.len());
    for &r in ranges {
        m.f32(r as f32);
    }
    m.len(0); // intensities
    m
}

/// Every robot's transform from `world` at frame `f`.
fn transforms(f: &Frame) -> Cdr {
    let mut m = Cdr::new();
    m.len(f.robots.len());
    for row in &f.robots {
        m.header(f.t, "world");
        m.string(&format!("robot_{}", row.id));
        m.xyz(row.x, row.y, 0.0);
        m.yaw(row.theta);
    }
    m
}

/// One marker (ADD), the fields ROS 2 Humble and later have.
#[derive(Clone, Copy)]
struct Marker<'a> {
    ns: &'a str,
    id: i32,
    kind: i32,
    pose: (f64, f64, f64),
    scale: (f64, f64, f64),
    color: [f32; 4],
    points: &'a [(f64, f64)],
    text: &'a str,
}

const CYLINDER: i32 = 3;
const SPHERE: i32 = 2;
const LINE_STRIP: i32 = 4;
const TEXT: i32 = 9;

fn marker(m: &mut Cdr, t: f64, k: &Marker) {
    m.header(t, "world");
    m.string(k.ns);
    m.i32(k.id);
    m.i32(k.kind);
    m.i32(0); // ADD
    m.xyz(k.pose.0, k.pose.1, 0.0);
    m.yaw(k.pose.2);
    m.xyz(k.scale.0, k.scale.1, k.scale.2);
    m.rgba(k.color);
    m.i32(0); // lifetime: for ever
    m.u32(0);
    m.u8(0); // frame_locked
    m.len(k.points.len());
    for &(x, y) in k.points {
        m.xyz(x, y, 0.0);
    }
    m.len(0); // colors
    m.string(""); // texture_resource
    m.header(0.0, ""); // texture: CompressedImage
    m.string("");
    m.len(0);
    m.len(0); // uv_coordinates
    m.string(k.text);
    m.string(""); // mesh_resource
    m.string(""); // mesh_file
    m.len(0);
    m.u8(0); // mesh_use_embedded_materials
}

/// The scene at frame `f`: obstacles, each robot (a sphere in its role's
/// colour and its id above it), the target.
fn marker_array(data: &RunData, f: &Frame) -> Cdr {
    let r = data.robot_radius();
    let mut all: Vec<(Marker, Vec<(f64, f64)>)> = Vec::new();
    let grey = [0.43, 0.43, 0.43, 0.8];
    for (i, o) in data.obstacles.iter().enumerate() {
        let id = i as i32;
        let m = |kind, pose, scale| Marker {
            ns: "obstacles",
            id,
            kind,
            pose,
            scale,
            color: grey,
            points: &[],
            text: "",
        };
        all.push(match o {
            Shape::Circle { center, radius } => (
                m(
                    CYLINDER,
                    (center.0, center.1, 0.0),
                    (2.0 * radius, 2.0 * radius, 0.3),
                ),
                vec![],
            ),
            Shape::Polygon(p) => {
                let mut ring = p.clone();
                ring.extend(p.first());
                (m(LINE_STRIP, (0.0, 0.0, 0.0), (0.05, 0.0, 0.0)), ring)
            }
            Shape::Segment(a, b) => (
                m(LINE_STRIP, (0.0, 0.0, 0.0), (0.05, 0.0, 0.0)),
                vec![*a, *b],
            ),
        });
    }
    let label: Vec<String> = f.robots.iter().map(|row| row.id.to_string()).collect();
    for (row, text) in f.robots.iter().zip(&label) {
        let color = match row.role {
            Role::Leader => [0.12, 0.31, 0.86, 1.0],
            Role::Follower => [0.08, 0.59, 0.16, 1.0],
            Role::Lost => [0.0, 0.0, 0.0, 1.0],
        };
        let d = 2.0 * r;
        let (id, pose) = (row.id as i32, (row.x, row.y, row.theta));
        all.push((
            Marker {
                ns: "robots",
                id,
                kind: SPHERE,
                pose,
                scale: (d, d, d),
                color,
                points: &[],
                text: "",
            },
            vec![],
        ));
        all.push((
            Marker {
                ns: "ids",
                id,
                kind: TEXT,
                pose: (row.x + r, row.y + r, 0.0),
                scale: (0.0, 0.0, 0.25),
                color: [0.1, 0.1, 0.1, 1.0],
                points: &[],
                text,
            },
            vec![],
        ));
    }
    for (s, t) in data.targets_at(f.t) {
        let d = 2.0 * r;
        all.push((
            Marker {
                ns: "target",
                id: s as i32,
                kind: SPHERE,
                pose: (t.x, t.y, t.theta),
                scale: (d, d, d),
                color: [0.86, 0.12, 0.12, 1.0],
                points: &[],
                text: "",
            },
            vec![],
        ));
    }
    let mut m = Cdr::new();
    m.len(all.len());
    for (k, pts) in &all {
        marker(&mut m, f.t, &Marker { points: pts, ..*k });
    }
    m
}

/// rosbag2's `metadata.yaml` (version 5: Humble reads it, later releases
/// too) for one MCAP file of `end` s.
fn metadata(file: &str, end: f64, topics: &[Topic]) -> String {
    let ns = (end * 1e9).round() as u64;
    let total: u64 = topics.iter().map(|t| t.count).sum();
    let mut y = format!(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  duration:\n    nanoseconds: {ns}\n  starting_time:\n    nanoseconds_since_epoch: 0\n  message_count: {total}\n  topics_with_message_count:\n"
    );
    for t in topics {
        y.push_str(&format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n      message_count: {}\n",
            t.name,
            t.ty.replacen('/', "/msg/", 1),
            t.count
        ));
    }
    y.push_str(&format!(
        "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: 0\n      duration:\n        nanoseconds: {ns}\n      message_count: {total}\n"
    ));
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cdr_aligns_each_primitive_from_the_header() {
        let mut m = Cdr::new();
        m.u8(1);
        m.f64(2.0);
        m.string("ab");
        m.u8(7);
        m.u32(9);
        let b = &m.0;
        assert_eq!(&b[..4], &[0, 1, 0, 0]);
        assert_eq!(b[4], 1);
        assert_eq!(&b[5..12], &[0; 7], "padding to 8");
        assert_eq!(&b[12..20], &2.0f64.to_le_bytes());
        assert_eq!(&b[20..24], &3u32.to_le_bytes(), "length with the NUL");
        assert_eq!(&b[24..27], b"ab\0");
        assert_eq!(b[27], 7);
        assert_eq!(&b[28..32], &9u32.to_le_bytes());
    }

    #[test]
    fn a_schema_lists_every_type_it_uses_once() {
        let s = schema("visualization_msgs/MarkerArray");
        for t in [
            "visualization_msgs/Marker",
            "std_msgs/Header",
            "builtin_interfaces/Time",
            "sensor_msgs/CompressedImage",
            "visualization_msgs/MeshFile",
            "geometry_msgs/Point",
        ] {
            assert_eq!(s.matches(&format!("MSG: {t}\n")).count(), 1, "{t}");
        }
        assert!(s.starts_with("visualization_msgs/Marker[] markers"));
    }
}
