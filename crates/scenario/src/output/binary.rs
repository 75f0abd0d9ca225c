//! `trace.bin`, the packed trace: `FMTRACE1`, a little-endian u32 header
//! length, the JSON header (version, row size, columns, role and
//! formation names), then rows of t f64, squad u32, id u32, role u8,
//! formation u16 and one f32 per remaining column, NaN where the CSV is
//! empty; little-endian. About a third of the CSV.

use formica_core::simulation::RobotSample;
use serde_json::{json, Value};

use super::rows::{pair, push_row, role_name, Frame, Row};

/// The magic of `trace.bin`.
pub const BIN_MAGIC: &[u8; 8] = b"FMTRACE1";
/// t f64, squad u32, id u32, role u8, formation u16, then 17 f32 columns.
pub const BIN_ROW_BYTES: usize = 8 + 4 + 4 + 1 + 2 + 17 * 4;
/// The fixed columns a row starts with.
const FIXED: [&str; 5] = ["t", "squad", "id", "role", "formation"];
/// The f32 columns of a `trace.bin` row, in order; NaN where the CSV is
/// empty.
pub const BIN_F32_COLUMNS: [&str; 17] = [
    "x", "y", "theta", "v", "omega", "scale", "rotation", "slot_x", "slot_y", "goal_x", "goal_y",
    "xe", "ye", "thetae", "lyapunov", "gap_x", "gap_y",
];
/// Role names of `trace.bin`, by code.
pub const BIN_ROLES: [&str; 3] = ["leader", "follower", "lost"];

/// The code of a role in `trace.bin` and the Python package: its index
/// in [`BIN_ROLES`].
pub fn role_code(role: formica_core::simulation::Role) -> u8 {
    (role_name::ROLES.iter().position(|&r| r == role)).unwrap_or(2) as u8
}

/// The file's start: magic, header length, header (formation names
/// `formations`, by code).
pub(crate) fn header(formations: &[String]) -> Vec<u8> {
    let columns: Vec<&str> = FIXED.into_iter().chain(BIN_F32_COLUMNS).collect();
    let header = json!({
        "version": 1,
        "row_bytes": BIN_ROW_BYTES,
        "columns": columns,
        "roles": BIN_ROLES,
        "formations": formations,
    })
    .to_string();
    let mut out = BIN_MAGIC.to_vec();
    out.extend_from_slice(&(header.len() as u32).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out
}

/// Sample `s` as a row, its formation coded `formation`.
pub(crate) fn row(s: &RobotSample, formation: u16) -> [u8; BIN_ROW_BYTES] {
    let mut row = [0u8; BIN_ROW_BYTES];
    row[0..8].copy_from_slice(&s.t.to_le_bytes());
    row[8..12].copy_from_slice(&s.squad.0.to_le_bytes());
    row[12..16].copy_from_slice(&s.id.0.to_le_bytes());
    row[16] = role_code(s.role);
    row[17..19].copy_from_slice(&formation.to_le_bytes());
    let nan = f64::NAN;
    let x = |p: Option<formica_core::geometry::Vec2>| p.map_or(nan, |p| p.x);
    let y = |p: Option<formica_core::geometry::Vec2>| p.map_or(nan, |p| p.y);
    let cols = [
        s.pose.pos.x,
        s.pose.pos.y,
        s.pose.theta,
        s.cmd.v,
        s.cmd.omega,
        s.scale,
        s.rotation,
        x(s.slot),
        y(s.slot),
        x(s.goal),
        y(s.goal),
        s.error.x,
        s.error.y,
        s.error.theta,
        s.lyapunov,
        x(s.gap),
        y(s.gap),
    ];
    for (k, v) in cols.into_iter().enumerate() {
        row[19 + 4 * k..23 + 4 * k].copy_from_slice(&(v as f32).to_le_bytes());
    }
    row
}

/// The header's names under `key`.
fn names(header: &Value, key: &str) -> Vec<String> {
    (header[key].as_array())
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default()
}

/// The file's header and where its rows begin.
fn read_header(bytes: &[u8]) -> Result<(Value, usize), String> {
    if bytes.len() < 12 || &bytes[..8] != BIN_MAGIC {
        return Err("not a formica binary trace (no FMTRACE1 magic)".into());
    }
    let hlen = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let body_at = 12usize
        .checked_add(hlen)
        .filter(|&e| e <= bytes.len())
        .ok_or("header runs past the end of the file")?;
    let header: Value =
        serde_json::from_slice(&bytes[12..body_at]).map_err(|e| format!("header: {e}"))?;
    if header["version"].as_u64() != Some(1) {
        return Err(format!("version {} (expected 1)", header["version"]));
    }
    Ok((header, body_at))
}

/// The frames of `trace.bin` (`bytes`); why not, if it is not one.
pub(crate) fn parse(bytes: &[u8]) -> Result<Vec<Frame>, String> {
    let (header, body_at) = read_header(bytes)?;
    let columns = names(&header, "columns");
    if columns.len() < FIXED.len() || columns[..FIXED.len()] != FIXED {
        return Err("columns do not start with t, squad, id, role, formation".into());
    }
    let floats = &columns[FIXED.len()..];
    let row_bytes = 19 + 4 * floats.len();
    if header["row_bytes"].as_u64() != Some(row_bytes as u64) {
        return Err("row size does not match its columns".into());
    }
    let body = &bytes[body_at..];
    if !body.len().is_multiple_of(row_bytes) {
        return Err("ends in the middle of a row (an unfinished write?)".into());
    }
    // Byte offsets of the columns, looked up once.
    let at: Vec<Option<usize>> = BIN_F32_COLUMNS
        .iter()
        .map(|n| floats.iter().position(|c| c == n).map(|k| 19 + 4 * k))
        .collect();
    if at[..5].iter().any(Option::is_none) {
        return Err("no x, y, theta, v or omega column".into());
    }
    let (roles, formations) = (names(&header, "roles"), names(&header, "formations"));
    let mut frames = Vec::new();
    for (n, r) in body.chunks_exact(row_bytes).enumerate() {
        push_row(&mut frames, decode(n, r, &at, &roles, &formations)?);
    }
    Ok(frames)
}

/// Row `n`, `r`, of a file whose f32 columns (in [`BIN_F32_COLUMNS`]
/// order) lie at byte offsets `at`.
fn decode(
    n: usize,
    r: &[u8],
    at: &[Option<usize>],
    roles: &[String],
    forms: &[String],
) -> Result<Row, String> {
    let f32_at = |k: usize| f32::from_le_bytes(r[k..k + 4].try_into().unwrap()) as f64;
    let get = |c: usize| at[c].map(f32_at);
    let or = |c: usize, d: f64| get(c).unwrap_or(d);
    let role = (roles.get(r[16] as usize))
        .and_then(|name| role_name::parse(name))
        .ok_or_else(|| format!("row {n}: role code {}", r[16]))?;
    let fcode = u16::from_le_bytes([r[17], r[18]]) as usize;
    let formation = forms
        .get(fcode)
        .ok_or_else(|| format!("row {n}: formation code {fcode}"))?;
    Ok(Row {
        t: f64::from_le_bytes(r[0..8].try_into().unwrap()),
        squad: u32::from_le_bytes(r[8..12].try_into().unwrap()),
        id: u32::from_le_bytes(r[12..16].try_into().unwrap()),
        role,
        x: or(0, f64::NAN),
        y: or(1, f64::NAN),
        theta: or(2, f64::NAN),
        v: or(3, f64::NAN),
        omega: or(4, f64::NAN),
        formation: formation.clone(),
        scale: or(5, 1.0),
        rotation: or(6, 0.0),
        slot: pair(get(7), get(8)),
        goal: pair(get(9), get(10)),
        xe: or(11, 0.0),
        ye: or(12, 0.0),
        thetae: or(13, 0.0),
        lyapunov: or(14, 0.0),
        gap: pair(get(15), get(16)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_row_is_the_size_its_header_says() {
        assert_eq!(BIN_ROW_BYTES, 19 + 4 * BIN_F32_COLUMNS.len());
    }

    #[test]
    fn a_row_reads_back_as_written() {
        let s = RobotSample {
            t: 1.25,
            id: formica_core::robot::RobotId(7),
            role: formica_core::simulation::Role::Follower,
            pose: formica_core::robot::Pose::new(1.5, -2.0, 0.25),
            slot: Some(formica_core::geometry::Vec2::new(3.0, 4.0)),
            ..RobotSample::default()
        };
        let mut bytes = header(&["triangle".into(), "line".into()]);
        bytes.extend_from_slice(&row(&s, 1));
        let frames = parse(&bytes).unwrap();
        let r = &frames[0].robots[0];
        assert_eq!(
            (r.t, r.id, r.role, r.formation.as_str()),
            (1.25, 7, s.role, "line")
        );
        assert_eq!((r.x, r.y, r.theta), (1.5, -2.0, 0.25));
        assert_eq!((r.slot, r.goal, r.gap), (Some((3.0, 4.0)), None, None));
        // Cut short, it says so.
        assert!(parse(&bytes[..bytes.len() - 3])
            .unwrap_err()
            .contains("middle of a row"));
    }
}
