//! The core stays readable at the large scale (issue 14): no source file
//! longer than 800 lines, no function outside the tests longer than 80.
//! The simulation once was one 1,950-line file whose step hid its phases.

use std::path::{Path, PathBuf};

const MAX_FILE_LINES: usize = 800;
const MAX_FN_LINES: usize = 80;

fn sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            sources(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// A function's name if `line` opens one (`fn`, with any visibility).
fn opens_fn(line: &str) -> Option<&str> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let at = words.iter().position(|w| *w == "fn")?;
    let before_ok = words[..at]
        .iter()
        .all(|w| w.starts_with("pub") || matches!(*w, "const" | "unsafe" | "async" | "extern"));
    if !before_ok {
        return None;
    }
    words.get(at + 1).and_then(|n| n.split(['(', '<']).next())
}

/// Functions longer than the bound in `text`: (name, lines), outside any
/// `#[cfg(test)]` module. A function ends at the first `}` at its indent.
fn long_functions(text: &str) -> Vec<(String, usize)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        if l.trim_start().starts_with("#[cfg(test)]") {
            break;
        }
        let Some(name) = opens_fn(l) else { continue };
        if l.trim_end().ends_with(';') {
            continue;
        }
        let indent = &l[..l.len() - l.trim_start().len()];
        let close = format!("{indent}}}");
        let end = (i + 1..lines.len())
            .find(|&j| lines[j] == close)
            .unwrap_or(i);
        if end + 1 - i > MAX_FN_LINES {
            out.push((name.to_string(), end + 1 - i));
        }
    }
    out
}

#[test]
fn no_core_file_or_function_outgrows_its_bound() {
    let mut files = Vec::new();
    sources(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("src"),
        &mut files,
    );
    assert!(files.len() > 20, "found {} files", files.len());
    let mut bad = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let n = text.lines().count();
        if n > MAX_FILE_LINES {
            bad.push(format!("{}: {n} lines", f.display()));
        }
        for (name, len) in long_functions(&text) {
            bad.push(format!("{}: fn {name}: {len} lines", f.display()));
        }
    }
    assert!(bad.is_empty(), "too long:\n{}", bad.join("\n"));
}

#[test]
fn the_checker_sees_a_long_function() {
    let body = "    let x = 1;\n".repeat(MAX_FN_LINES);
    let text = format!("pub(super) fn long(a: u32) {{\n{body}}}\nfn short() {{\n}}\n");
    assert_eq!(
        long_functions(&text),
        vec![("long".to_string(), MAX_FN_LINES + 2)]
    );
}
