//! The pictures of a run: every file exists, decodes, has its size, and
//! shows what it should (robot-coloured pixels where robots are); the
//! paper scenario's trajectories match the committed golden image.

use std::path::{Path, PathBuf};
use std::process::Command;

/// A decoded picture: its size and RGBA pixels.
struct Img {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
}

impl Img {
    fn open(path: &Path) -> Img {
        let bytes = std::fs::read(path).unwrap();
        let p = resvg::tiny_skia::Pixmap::decode_png(&bytes).unwrap();
        // Opaque pictures: premultiplied is plain RGBA.
        Img {
            width: p.width(),
            height: p.height(),
            rgba: p.data().to_vec(),
        }
    }
    fn pixels(&self) -> impl Iterator<Item = &[u8]> {
        self.rgba.chunks_exact(4)
    }
}

/// The frames of a GIF, as full RGBA pictures.
fn gif_frames(path: &Path) -> Vec<Img> {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (w, h) = (d.width() as u32, d.height() as u32);
    let mut frames = Vec::new();
    while let Some(f) = d.read_next_frame().unwrap() {
        assert_eq!((f.width as u32, f.height as u32), (w, h), "a partial frame");
        frames.push(Img {
            width: w,
            height: h,
            rgba: f.buffer.to_vec(),
        });
    }
    frames
}

fn run_paper(name: &str, extra: &[&str]) -> PathBuf {
    let out = std::env::temp_dir().join(format!("formica-render-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut args = vec![
        "run",
        "--out",
        out.to_str().unwrap(),
        "-q",
        "--gif-seconds",
        "1.5",
        "--gif-width",
        "400",
        "--gif-fps",
        "8",
    ];
    args.extend_from_slice(extra);
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args(&args)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

/// Pixels within `tol` of `c` (per channel).
fn count(img: &Img, c: [u8; 3], tol: i32) -> usize {
    img.pixels()
        .filter(|p| (0..3).all(|i| (p[i] as i32 - c[i] as i32).abs() <= tol))
        .count()
}

#[test]
fn every_picture_is_there_valid_and_not_blank() {
    let out = run_paper("all", &[]);
    // Sized for a two-column paper at 300 dpi: the trajectories and the
    // stacked panels the page's width (7.16 in), the single panels one
    // column's (3.5 in).
    let traj = Img::open(&out.join("trajectories.png"));
    assert_eq!(traj.width, 2148);
    assert!(traj.height > 600 && traj.height < 2400, "{}", traj.height);
    // Leader blue, follower green, target red, obstacle grey: each drawn.
    for (what, c, least) in [
        ("leader", [30, 80, 220], 500),
        ("follower", [20, 150, 40], 1500),
        ("target", [220, 30, 30], 300),
    ] {
        let n = count(&traj, c, 60);
        assert!(n >= least, "{what}: only {n} pixels of its colour");
    }
    let grey = count(&traj, [150, 150, 150], 25);
    assert!(grey > 5000, "obstacles: {grey} grey pixels");
    for (f, w, (h0, h1)) in [
        ("curves", 2148, (1500, 1800)),
        ("posture_error", 2148, (1500, 1800)),
        ("lyapunov", 1050, (700, 1100)),
        ("formation_error", 1050, (700, 1100)),
    ] {
        let img = Img::open(&out.join(format!("{f}.png")));
        let h = img.height;
        assert_eq!(img.width, w, "{f}");
        assert!(h0 <= h && h <= h1, "{f}: {h} px high");
        let white = count(&img, [255, 255, 255], 0);
        let total = (w * h) as usize;
        assert!(
            white < total * 97 / 100,
            "{f} is blank ({white} of {total} white)"
        );
        assert!(white > total / 3, "{f} is all ink");
    }
    // Each figure as SVG too, sized in inches, its text as outlines (it
    // needs no font where it is opened).
    for f in [
        "trajectories",
        "curves",
        "posture_error",
        "lyapunov",
        "formation_error",
    ] {
        let svg = std::fs::read_to_string(out.join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg width=\"") && svg.trim_end().ends_with("</svg>"));
        assert!(svg[..60].contains("in\" height="), "{f}: {}", &svg[..60]);
        assert!(svg.matches("<path").count() > 50, "{f}: too few shapes");
        assert!(!svg.contains("<text"), "{f}: text not outlined");
    }
    let frames = gif_frames(&out.join("animation.gif"));
    assert_eq!(frames.len(), 12);
    let (a, b) = (&frames[0], &frames[frames.len() - 1]);
    assert_eq!(a.width, 400);
    let changed = a.pixels().zip(b.pixels()).filter(|(p, q)| p != q).count();
    assert!(
        changed > 500,
        "the animation does not move ({changed} pixels change)"
    );
    let html = std::fs::read_to_string(out.join("viewer.html")).unwrap();
    assert!(html.contains("id=\"run-data\"") && html.contains("\"robots\""));
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "the viewer must not reach for the network"
    );
    assert!(!out.read_dir().unwrap().any(|e| e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .contains(".tmp.")));
    let _ = std::fs::remove_dir_all(&out);
}

fn diff_fraction(a: &Img, b: &Img) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height), "sizes differ");
    let n = a
        .pixels()
        .zip(b.pixels())
        .filter(|(p, q)| {
            (0..3)
                .map(|i| (p[i] as i32 - q[i] as i32).abs())
                .sum::<i32>()
                > 60
        })
        .count();
    n as f64 / (a.width * a.height) as f64
}

#[test]
fn paper_trajectories_match_the_golden_image() {
    // Regenerate after a deliberate change of behaviour or style with
    //   cargo run --release -- run --out runs/six && cp runs/six/trajectories.png docs/img/paper-six-robots.png
    let out = run_paper("golden", &["--no-gif"]);
    let got = Img::open(&out.join("trajectories.png"));
    let golden = Img::open(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/img/paper-six-robots.png"),
    );
    let d = diff_fraction(&got, &golden);
    assert!(
        d < 0.01,
        "{:.2}% of pixels differ from the golden image",
        d * 100.0
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn slot_lines_are_drawn_only_when_asked_for() {
    let plain = run_paper("no-slot-lines", &["--no-gif"]);
    let lines = run_paper("slot-lines", &["--no-gif", "--slot-lines"]);
    let (a, b) = (
        Img::open(&plain.join("trajectories.png")),
        Img::open(&lines.join("trajectories.png")),
    );
    // The lines are thin and black: more dark pixels with them.
    let dark = |img: &Img| count(img, [0, 0, 0], 90);
    assert!(
        dark(&b) > dark(&a) + 500,
        "{} vs {} dark pixels",
        dark(&b),
        dark(&a)
    );
    let _ = std::fs::remove_dir_all(&plain);
    let _ = std::fs::remove_dir_all(&lines);
}

#[test]
fn render_refuses_a_folder_that_is_not_a_run() {
    let dir = std::env::temp_dir().join(format!("formica-render-empty-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args(["render", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a run folder"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_squads_target_is_in_the_viewer() {
    // Two squads bound for each other's side: the viewer carries both
    // targets, each where its target.csv rows put it (it carried squad
    // 0's alone, and the other squad seemed to chase nothing).
    let out = std::env::temp_dir().join(format!("formica-render-{}-squads", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let scenario = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/squads-head-on.toml"
    );
    let o = Command::new(env!("CARGO_BIN_EXE_formica"))
        .args([
            "run",
            scenario,
            "--out",
            out.to_str().unwrap(),
            "-q",
            "--no-gif",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(out.join("viewer.html")).unwrap();
    let start = html.find("id=\"run-data\"").unwrap();
    let body = &html[start..];
    let (a, b) = (body.find('>').unwrap() + 1, body.find("</script>").unwrap());
    let data: serde_json::Value = serde_json::from_str(&body[a..b]).unwrap();
    let targets = data["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 2);
    // The first frame's targets against target.csv's first rows.
    let csv = std::fs::read_to_string(out.join("target.csv")).unwrap();
    for (s, line) in csv.lines().skip(1).take(2).enumerate() {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(f[1] as usize, s, "{line}");
        let x = targets[s][0][0].as_f64().unwrap();
        let y = targets[s][1][0].as_f64().unwrap();
        assert!(
            (x - f[2]).abs() < 1e-3 && (y - f[3]).abs() < 1e-3,
            "{s}: {x}, {y} vs {line}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}
