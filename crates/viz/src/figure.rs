//! Figures for print. Every static picture is drawn once, with plotters'
//! SVG backend, in units of half a point, at a size chosen for a
//! two-column paper ([`Size`]); usvg then lays its text out with the bundled
//! DejaVu Sans (shaped, kerned), resvg rasterises it anti-aliased for the
//! PNG, and the SVG is written back with the text as outlines, so it shows
//! the same in any viewer and needs no font installed.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{draw_err, finish, tmp_path, VizError};

/// Drawing units per inch: a tenth of a point (72 points an inch), fine
/// enough that plotters' whole-unit coordinates and line widths draw
/// smooth curves at 300 dpi.
pub const UNITS_PER_IN: f64 = 720.0;
/// Units per point.
pub const PT: f64 = UNITS_PER_IN / 72.0;
/// The PNG's resolution: print quality.
pub const DPI: f64 = 300.0;
/// Text width of a two-column page (IEEE: 7.16 in) and one column's (3.5 in).
pub const DOUBLE_COLUMN_IN: f64 = 7.16;
pub const SINGLE_COLUMN_IN: f64 = 3.5;

/// Font sizes in units: tick labels and legend 8 pt, axis labels and
/// titles 9 pt (a paper's caption size).
pub const TICK: f64 = 8.0 * PT;
pub const LABEL: f64 = 9.0 * PT;

/// `w` points in units, for a line width or a length.
pub fn pt(w: f64) -> u32 {
    (w * PT).round() as u32
}

/// A figure's printed size, inches.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Size {
    pub width_in: f64,
    pub height_in: f64,
}

impl Size {
    /// The drawing area in units.
    pub fn units(self) -> (u32, u32) {
        (
            (self.width_in * UNITS_PER_IN).round() as u32,
            (self.height_in * UNITS_PER_IN).round() as u32,
        )
    }
}

/// Draws a figure with `paint` and writes `{stem}.png` (and `{stem}.svg`
/// when `svg`) into `dir`, each through a `.tmp` file.
pub fn write(
    dir: &Path,
    stem: &str,
    size: Size,
    svg: bool,
    paint: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), VizError>,
) -> Result<(), VizError> {
    let source = draw(size, paint)?;
    let tree = layout(&source)?;
    let png_name = format!("{stem}.png");
    let png = raster(&tree, size)?;
    let path = tmp_path(dir, &png_name);
    std::fs::write(&path, png)
        .map_err(|e| VizError::Write(path.display().to_string(), e.to_string()))?;
    finish(dir, &png_name)?;
    if svg {
        let name = format!("{stem}.svg");
        let path = tmp_path(dir, &name);
        std::fs::write(&path, outlined(&tree, size))
            .map_err(|e| VizError::Write(path.display().to_string(), e.to_string()))?;
        finish(dir, &name)?;
    }
    Ok(())
}

/// The figure as plotters draws it: SVG with `<text>` elements.
pub fn draw(
    size: Size,
    paint: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), VizError>,
) -> Result<String, VizError> {
    crate::register_font();
    let mut source = String::new();
    {
        let root = SVGBackend::with_string(&mut source, size.units()).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        paint(&root)?;
        root.present().map_err(draw_err)?;
    }
    Ok(source)
}

/// Parses the SVG and lays its text out with the bundled font.
fn layout(source: &str) -> Result<usvg::Tree, VizError> {
    let resolver = usvg::FontdbResolver::new(|| {
        let mut db = usvg::fontdb::Database::new();
        db.load_font_data(crate::FONT.to_vec());
        db.set_sans_serif_family("DejaVu Sans");
        db
    });
    let opts = usvg::Options {
        font_family: "DejaVu Sans".into(),
        ..usvg::Options::default()
    };
    let resolvers = usvg::Resolvers {
        font: &resolver,
        ..usvg::Resolvers::default()
    };
    usvg::Tree::from_str(source, &opts, &resolvers).map_err(draw_err)
}

/// The PNG at [`DPI`], anti-aliased.
fn raster(tree: &usvg::Tree, size: Size) -> Result<Vec<u8>, VizError> {
    let (w, h) = (
        (size.width_in * DPI).round() as u32,
        (size.height_in * DPI).round() as u32,
    );
    let mut pixmap = resvg::tiny_skia::Pixmap::new(w, h)
        .ok_or_else(|| VizError::Draw(format!("a {w} x {h} picture")))?;
    pixmap.fill(resvg::tiny_skia::Color::WHITE);
    let s = (DPI / UNITS_PER_IN) as f32;
    resvg::render(
        tree,
        resvg::tiny_skia::Transform::from_scale(s, s),
        &mut pixmap.as_mut(),
    );
    pixmap.encode_png().map_err(draw_err)
}

/// The SVG with its text as outlines, sized in inches.
fn outlined(tree: &usvg::Tree, size: Size) -> String {
    let body = tree.to_string(&usvg::WriteOptions {
        indent: usvg::Indent::None,
        coordinates_precision: 3,
        ..usvg::WriteOptions::default()
    });
    let (w, h) = size.units();
    match body.split_once(" xmlns=") {
        Some((_, rest)) => format!(
            "<svg width=\"{}in\" height=\"{}in\" viewBox=\"0 0 {w} {h}\" xmlns={rest}",
            size.width_in, size.height_in
        ),
        None => body,
    }
}

/// A tick label: the value with no more digits than it needs ("5", not
/// "5.0"; "0.25"), never "-0", and a true minus sign.
pub fn tick(v: &f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    match s {
        "-0" | "" => "0".to_string(),
        s => s.replace('-', "\u{2212}"),
    }
}

/// One entry of a legend: how its mark is drawn, and its label.
#[derive(Clone, Debug)]
pub struct Entry {
    pub label: String,
    pub mark: Mark,
}

/// A legend's mark.
#[derive(Clone, Copy, Debug)]
pub enum Mark {
    /// A line of this colour and width (points).
    Line(RGBAColor, f64),
    /// A dashed line.
    Dashed(RGBAColor, f64),
    /// A filled disc.
    Disc(RGBAColor),
    /// A ring.
    Ring(RGBAColor),
    /// A filled box (a shaded span).
    Box(RGBAColor),
}

impl Entry {
    pub fn new(label: impl Into<String>, mark: Mark) -> Self {
        Entry {
            label: label.into(),
            mark,
        }
    }
}

/// Room a legend of `entries` takes below a chart `width` units wide:
/// its height in units.
pub fn legend_height(entries: &[Entry], width: u32) -> u32 {
    let rows = flow(entries, width).last().map_or(0, |p| p.1 + 1);
    (rows as f64 * ROW + 4.0 * PT) as u32
}

const ROW: f64 = 11.0 * PT;
const SWATCH: f64 = 14.0 * PT;

/// Each entry's left end and row, centred on a strip `width` units
/// wide: one row when they all fit, else a grid of equal columns (so
/// that the columns line up).
fn flow(entries: &[Entry], width: u32) -> Vec<(f64, usize)> {
    let style = (crate::plots::FONT_NAME, TICK).into_font();
    let widths: Vec<f64> = entries
        .iter()
        .map(|e| {
            let text = style.box_size(&e.label).map_or(60, |b| b.0) as f64;
            SWATCH + 4.0 * PT + text + 10.0 * PT
        })
        .collect();
    let (w, total) = (width as f64, widths.iter().sum::<f64>());
    if total <= w {
        let mut x = (w - total) / 2.0;
        return widths
            .iter()
            .map(|dx| {
                x += dx;
                (x - dx, 0)
            })
            .collect();
    }
    let col = widths.iter().copied().fold(0.0, f64::max);
    let cols = ((w / col) as usize).max(1);
    let left = ((w - cols as f64 * col) / 2.0).max(0.0);
    (0..entries.len())
        .map(|i| (left + (i % cols) as f64 * col, i / cols))
        .collect()
}

/// Draws a legend on `area` (a strip below a chart): entries in rows,
/// left to right, centred.
pub fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
) -> Result<(), VizError> {
    let (w, _) = area.dim_in_pixel();
    let style = (crate::plots::FONT_NAME, TICK).into_font();
    for (e, (x, row)) in entries.iter().zip(flow(entries, w)) {
        let (x, y) = (x as i32, (2.0 * PT + (row as f64 + 0.5) * ROW) as i32);
        mark(area, e.mark, x, y)?;
        let tx = x + (SWATCH + 4.0 * PT) as i32;
        let anchor = plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Left,
            plotters::style::text_anchor::VPos::Center,
        );
        area.draw(&Text::new(
            e.label.clone(),
            (tx, y),
            TextStyle::from(style.clone()).pos(anchor),
        ))
        .map_err(draw_err)?;
    }
    Ok(())
}

/// One legend mark, its left end at (x, y).
fn mark<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: Mark,
    x: i32,
    y: i32,
) -> Result<(), VizError> {
    let sw = SWATCH as i32;
    let r = (2.2 * PT) as i32;
    match m {
        Mark::Line(c, w) => area.draw(&PathElement::new(
            vec![(x, y), (x + sw, y)],
            c.stroke_width(pt(w)),
        )),
        Mark::Dashed(c, w) => area.draw(&plotters::element::DashedPathElement::new(
            vec![(x, y), (x + sw, y)],
            (2.0 * PT) as u32,
            (1.5 * PT) as u32,
            c.stroke_width(pt(w)),
        )),
        Mark::Disc(c) => area.draw(&Circle::new((x + sw / 2, y), r, c.filled())),
        Mark::Ring(c) => area.draw(&Circle::new((x + sw / 2, y), r, c.stroke_width(pt(0.6)))),
        Mark::Box(c) => area.draw(&Rectangle::new([(x, y - r), (x + sw, y + r)], c.filled())),
    }
    .map_err(draw_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_print_no_more_digits_than_they_need() {
        for (v, s) in [
            (5.0, "5"),
            (10.0, "10"),
            (-0.0, "0"),
            (-0.0001, "0"),
            (0.25, "0.25"),
            (0.30000000000000004, "0.3"),
            (-2.5, "\u{2212}2.5"),
            (1e-3, "0.001"),
        ] {
            assert_eq!(tick(&v), s, "{v}");
        }
    }

    /// The laid-out width of `text` at 9 pt, units.
    fn width_of(text: &str) -> f32 {
        let size = Size {
            width_in: 6.0,
            height_in: 1.0,
        };
        let source = draw(size, |root| {
            root.draw(&Text::new(text, (20, 40), (crate::plots::FONT_NAME, LABEL)))
                .map_err(draw_err)
        })
        .unwrap();
        let tree = layout(&source).unwrap();
        fn text_width(g: &usvg::Group) -> Option<f32> {
            g.children().iter().find_map(|n| match n {
                usvg::Node::Text(t) => Some(t.abs_bounding_box().width()),
                usvg::Node::Group(g) => text_width(g),
                _ => None,
            })
        }
        text_width(tree.root()).expect("a text node")
    }

    #[test]
    fn text_is_kerned() {
        // Without kerning "AVAV…" is as wide as "AAAAA" and "VVVVV" laid
        // end to end (the same advances); DejaVu Sans kerns A-V and V-A
        // pairs, so shaped text is narrower (plotters' own raster text
        // drew glyph by glyph: "foll ower").
        let apart = width_of("AAAAA") + width_of("VVVVV");
        let kerned = width_of("AVAVAVAVAV");
        assert!(
            kerned < apart - 3.0 * PT as f32,
            "{kerned} vs {apart}: not kerned"
        );
    }

    #[test]
    fn text_is_shaped_with_the_bundled_font_and_written_as_outlines() {
        let size = Size {
            width_in: 2.0,
            height_in: 1.0,
        };
        let source = draw(size, |root| {
            root.draw(&Text::new(
                "follower",
                (20, 40),
                (crate::plots::FONT_NAME, LABEL),
            ))
            .map_err(draw_err)
        })
        .unwrap();
        assert!(source.contains("follower"));
        let tree = layout(&source).unwrap();
        let svg = outlined(&tree, size);
        assert!(svg.starts_with("<svg width=\"2in\" height=\"1in\" viewBox=\"0 0 1440 720\""));
        assert!(!svg.contains("<text"), "text left as text: {svg}");
        assert!(svg.contains("<path"), "no outlines");
        // The raster has ink where the word is, in grey levels (anti-aliased).
        let png = raster(&tree, size).unwrap();
        let img = resvg::tiny_skia::Pixmap::decode_png(&png).unwrap();
        assert_eq!((img.width(), img.height()), (600, 300));
        let px = img.pixels();
        let dark = px.iter().filter(|p| p.red() < 100).count();
        let grey = px.iter().filter(|p| (100..230).contains(&p.red())).count();
        assert!(dark > 200, "{dark} dark pixels");
        assert!(grey > 50, "{grey} grey pixels: not anti-aliased");
    }
}
