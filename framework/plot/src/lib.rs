//! SKIL's charts. A chart is a [`Chart`]: code that draws on any plotters backend. [`render`]
//! draws it into SVG (text stays text) or PNG (an RGB raster), so one chart definition gives
//! both files.
//!
//! plotters lays text out with `ab_glyph` and the font this crate embeds (Ubuntu Light for
//! `sans-serif` and `serif`, Hack for `monospace`, from the `epaint_default_fonts` crate), so
//! a PNG's labels render on a machine with no system fonts, as CI machines and containers
//! often are. [`register_fonts`] runs before every render; a crate that draws with plotters
//! itself must call it first (the workspace builds plotters with `ab_glyph`, which has no
//! fonts until they are registered).

#![warn(missing_docs)]

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, DrawingAreaErrorKind, DrawingBackend};
use plotters::prelude::{IntoDrawingArea, SVGBackend};
use plotters::style::FontStyle;

/// What can go wrong while drawing a chart.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// An embedded font did not parse (a broken build of the font crate).
    #[error("chart font `{0}` does not parse")]
    Font(&'static str),
    /// plotters failed while drawing.
    #[error("drawing the chart: {0}")]
    Draw(String),
    /// The PNG encoder failed.
    #[error("encoding the chart as PNG: {0}")]
    Encode(String),
    /// A file name whose extension is neither `.svg` nor `.png`.
    #[error("chart file {0}: the extension must be `.svg` or `.png`")]
    Extension(String),
    /// A zero-sized canvas.
    #[error("chart size {0}×{1}: both sides must be ≥ 1 pixel")]
    Size(u32, u32),
}

/// The result of drawing on backend `DB`.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A chart: draws itself on a drawing area of any backend.
pub trait Chart {
    /// Draws the chart on `root`, which covers the whole canvas and is not yet filled.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// The file formats [`render`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics, text as `<text>` elements.
    Svg,
    /// An 8-bit RGB raster.
    Png,
}

impl Format {
    /// The format a file name asks for, by its extension (case-insensitive).
    pub fn from_path(path: &Path) -> Result<Self, PlotError> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("svg") => Ok(Self::Svg),
            Some("png") => Ok(Self::Png),
            _ => Err(PlotError::Extension(path.display().to_string())),
        }
    }
}

/// Registers the embedded fonts with plotters (once per process; later calls return the first
/// call's result).
pub fn register_fonts() -> Result<(), PlotError> {
    static DONE: OnceLock<Result<(), &'static str>> = OnceLock::new();
    let result = DONE.get_or_init(|| {
        let fonts: [(&str, &'static [u8], &'static str); 3] = [
            (
                "sans-serif",
                epaint_default_fonts::UBUNTU_LIGHT,
                "Ubuntu Light",
            ),
            ("serif", epaint_default_fonts::UBUNTU_LIGHT, "Ubuntu Light"),
            ("monospace", epaint_default_fonts::HACK_REGULAR, "Hack"),
        ];
        for (family, bytes, name) in fonts {
            plotters::style::register_font(family, FontStyle::Normal, bytes).map_err(|_| name)?;
        }
        Ok(())
    });
    result.map_err(PlotError::Font)
}

/// Draws `chart` on a `width × height` canvas and returns the file's bytes in `format`.
pub fn render(
    chart: &impl Chart,
    format: Format,
    (width, height): (u32, u32),
) -> Result<Vec<u8>, PlotError> {
    if width == 0 || height == 0 {
        return Err(PlotError::Size(width, height));
    }
    register_fonts()?;
    let draw_err = |e: &dyn std::fmt::Display| PlotError::Draw(e.to_string());
    match format {
        Format::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
                chart.draw(&root).map_err(|e| draw_err(&e))?;
                root.present().map_err(|e| draw_err(&e))?;
            }
            Ok(svg.into_bytes())
        }
        Format::Png => {
            let mut rgb = vec![255u8; width as usize * height as usize * 3];
            {
                let root =
                    BitMapBackend::with_buffer(&mut rgb, (width, height)).into_drawing_area();
                chart.draw(&root).map_err(|e| draw_err(&e))?;
                root.present().map_err(|e| draw_err(&e))?;
            }
            let image = image::RgbImage::from_raw(width, height, rgb)
                .ok_or_else(|| PlotError::Encode("buffer size".into()))?;
            let mut png = Vec::new();
            image
                .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                .map_err(|e| PlotError::Encode(e.to_string()))?;
            Ok(png)
        }
    }
}

/// [`render`] in the format of `path`'s extension (the caller writes the bytes, e.g.
/// atomically).
pub fn render_for(chart: &impl Chart, path: &Path, size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    render(chart, Format::from_path(path)?, size)
}
