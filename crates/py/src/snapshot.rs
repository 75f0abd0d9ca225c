//! Snapshots: a simulation as bytes, and back.
//!
//! A run is a function of its scenario, its seed and the commands given
//! from outside at each step (the core is deterministic, whatever the
//! threads), so a snapshot holds those and the step it was taken at, and
//! a restore sets the scenario up afresh and replays it: the restored
//! simulation then continues bit for bit as the original does. A restore
//! costs the steps it replays. Floats are kept as their bits.

use serde_json::{json, Value};

const FORMAT: &str = "formica-snapshot";
const VERSION: u64 = 1;

/// What a simulation was made from.
#[derive(Clone, Debug)]
pub(crate) struct Source {
    pub text: String,
    /// Names the scenario in messages.
    pub file: String,
    pub name: String,
    pub seed: Option<u64>,
    pub record_every: u64,
}

impl Source {
    pub fn new(text: String, file: String, name: &str, seed: Option<u64>, every: u64) -> Source {
        Source {
            text,
            file,
            name: name.to_string(),
            seed,
            record_every: every,
        }
    }
}

/// A command given from outside, at the step it was carried out in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Logged {
    pub step: u64,
    pub id: u32,
    pub v: f64,
    pub omega: f64,
    pub safety: bool,
}

/// The snapshot of a simulation made from `source`, given `log`, at `steps`.
pub(crate) fn encode(source: &Source, log: &[Logged], steps: u64) -> Vec<u8> {
    let commands: Vec<Value> = log
        .iter()
        .map(|c| json!([c.step, c.id, c.v.to_bits(), c.omega.to_bits(), c.safety]))
        .collect();
    json!({
        "format": FORMAT,
        "version": VERSION,
        "formica": env!("CARGO_PKG_VERSION"),
        "scenario": source.text,
        "file": source.file,
        "name": source.name,
        "seed": source.seed,
        "record_every": source.record_every,
        "steps": steps,
        "commands": commands,
    })
    .to_string()
    .into_bytes()
}

/// What [`encode`] wrote, checked: the source, the log, the steps.
pub(crate) fn decode(bytes: &[u8]) -> Result<(Source, Vec<Logged>, u64), String> {
    let v: Value =
        serde_json::from_slice(bytes).map_err(|e| format!("not a formica snapshot ({e})"))?;
    if v["format"] != FORMAT {
        return Err("not a formica snapshot (no \"format\": \"formica-snapshot\")".into());
    }
    if v["version"] != VERSION {
        return Err(format!(
            "snapshot format version {}: this formica reads version {VERSION}",
            v["version"]
        ));
    }
    let made_by = v["formica"].as_str().unwrap_or("?");
    if made_by != env!("CARGO_PKG_VERSION") {
        return Err(format!(
            "a snapshot of formica {made_by}: this is formica {}, whose runs may differ",
            env!("CARGO_PKG_VERSION")
        ));
    }
    let text = (v["scenario"].as_str()).ok_or("snapshot: \"scenario\" is not text")?;
    let str_of = |k: &str| {
        v[k].as_str()
            .map(str::to_string)
            .ok_or(format!("snapshot: \"{k}\" is not text"))
    };
    let u64_of = |k: &str| {
        v[k].as_u64()
            .ok_or(format!("snapshot: \"{k}\" is not a count"))
    };
    let seed = match &v["seed"] {
        Value::Null => None,
        s => Some(s.as_u64().ok_or("snapshot: \"seed\" is not a count")?),
    };
    let source = Source {
        text: text.to_string(),
        file: str_of("file")?,
        name: str_of("name")?,
        seed,
        record_every: u64_of("record_every")?,
    };
    let steps = u64_of("steps")?;
    let rows = v["commands"]
        .as_array()
        .ok_or("snapshot: \"commands\" is not a list")?;
    let mut log = Vec::with_capacity(rows.len());
    for (k, row) in rows.iter().enumerate() {
        let bad = || format!("snapshot: commands[{k}] is not [step, id, v, omega, safety]");
        let r = row.as_array().filter(|r| r.len() == 5).ok_or_else(bad)?;
        let c = Logged {
            step: r[0].as_u64().ok_or_else(bad)?,
            id: r[1]
                .as_u64()
                .and_then(|i| u32::try_from(i).ok())
                .ok_or_else(bad)?,
            v: f64::from_bits(r[2].as_u64().ok_or_else(bad)?),
            omega: f64::from_bits(r[3].as_u64().ok_or_else(bad)?),
            safety: r[4].as_bool().ok_or_else(bad)?,
        };
        let in_order = log.last().is_none_or(|p: &Logged| p.step <= c.step);
        if c.step >= steps || !in_order {
            return Err(format!(
                "snapshot: commands[{k}] at step {} is out of order or after step {steps}",
                c.step
            ));
        }
        log.push(c);
    }
    Ok((source, log, steps))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source() -> Source {
        Source::new("name = \"x\"".into(), "<x>".into(), "x", Some(3), 1)
    }

    #[test]
    fn a_snapshot_reads_back_as_written_bit_for_bit() {
        let log = vec![
            Logged {
                step: 0,
                id: 2,
                v: 0.1 + 0.2,
                omega: -1e-300,
                safety: true,
            },
            Logged {
                step: 4,
                id: 0,
                v: f64::MIN_POSITIVE,
                omega: 0.7,
                safety: false,
            },
        ];
        let bytes = encode(&source(), &log, 9);
        let (s, l, steps) = decode(&bytes).unwrap();
        assert_eq!(
            (s.text, s.seed, s.record_every, steps),
            (source().text, Some(3), 1, 9)
        );
        assert_eq!(l, log);
        assert_eq!(l[0].v.to_bits(), (0.1f64 + 0.2).to_bits());
    }

    #[test]
    fn bytes_that_are_not_a_snapshot_are_refused_with_the_reason() {
        assert!(decode(b"junk")
            .unwrap_err()
            .contains("not a formica snapshot"));
        let mut v: Value = serde_json::from_slice(&encode(&source(), &[], 2)).unwrap();
        v["formica"] = json!("0.0.0-other");
        let e = decode(v.to_string().as_bytes()).unwrap_err();
        assert!(e.contains("formica 0.0.0-other"), "{e}");
        let late = [Logged {
            step: 5,
            id: 0,
            v: 0.0,
            omega: 0.0,
            safety: true,
        }];
        let e = decode(&encode(&source(), &late, 2)).unwrap_err();
        assert!(e.contains("after step 2"), "{e}");
    }
}
