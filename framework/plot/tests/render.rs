//! One chart into both formats: the PNG has the canvas's size and its caption's glyphs are
//! drawn (the embedded font works without system fonts); the SVG keeps the caption as text.

use std::path::Path;

use plotters::prelude::*;
use skil_plot::{Chart, DrawResult, Format, PlotError, render, render_for};

/// A caption over an empty region and one red line.
struct Line;

impl Chart for Line {
    fn draw<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> DrawResult<DB> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(root)
            .caption("loss over steps", ("sans-serif", 30))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0f64..10.0, 0.0f64..1.0)?;
        chart.configure_mesh().x_desc("step").draw()?;
        chart.draw_series(LineSeries::new([(0.0, 0.0), (10.0, 1.0)], RED))?;
        Ok(())
    }
}

#[test]
fn png_has_the_canvas_size_and_rendered_caption_glyphs() {
    let bytes = render(&Line, Format::Png, (320, 200)).expect("render");
    let image = image::load_from_memory(&bytes).expect("a PNG").to_rgb8();
    assert_eq!(image.dimensions(), (320, 200));
    // The caption is centred in the top 40 rows; nothing else is drawn there.
    let dark = (0..40)
        .flat_map(|y| (0..320).map(move |x| (x, y)))
        .filter(|&(x, y)| image.get_pixel(x, y).0.iter().all(|&c| c < 128))
        .count();
    assert!(dark > 100, "caption glyph pixels: {dark}");
    // The red line runs from the bottom left to the top right of the plot area.
    let red = image
        .pixels()
        .filter(|p| p.0[0] > 200 && p.0[1] < 80 && p.0[2] < 80)
        .count();
    assert!(red > 100, "red line pixels: {red}");
}

#[test]
fn svg_keeps_text_as_text() {
    let bytes = render_for(&Line, Path::new("chart.SVG"), (320, 200)).expect("render");
    let svg = String::from_utf8(bytes).expect("utf-8");
    assert!(svg.starts_with("<svg"), "{}", &svg[..40.min(svg.len())]);
    assert!(svg.contains(">\nloss over steps\n</text>"), "{svg}");
    assert!(svg.contains(">\nstep\n</text>"));
}

#[test]
fn refuses_unknown_extensions_and_empty_canvases() {
    let e = render_for(&Line, Path::new("chart.jpg"), (10, 10)).unwrap_err();
    assert!(
        matches!(e, PlotError::Extension(ref p) if p == "chart.jpg"),
        "{e}"
    );
    let e = render(&Line, Format::Png, (0, 10)).unwrap_err();
    assert_eq!(
        e.to_string(),
        "chart size 0×10: both sides must be ≥ 1 pixel"
    );
}
