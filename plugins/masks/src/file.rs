//! `file`: a mask drawn by hand (or by another tool) and saved as a PNG.

use std::path::{Path, PathBuf};

use skil_core::plugin::{
    MaskSource, ParamDoc, ParamReader, PluginError, PluginResult, Registry, kind,
};
use skil_core::types::{CameraFrame, Mask, ShapeError};

use crate::PREFIX;

const NAME: &str = "file";

/// A fixed mask read from a PNG: a pixel is selected when any colour channel is non-zero (alpha is
/// ignored, so an opaque black-and-white drawing works as well as a grey or colour label image).
#[derive(Debug, Clone, PartialEq)]
pub struct FileMask {
    path: PathBuf,
    mask: Mask,
}

impl FileMask {
    /// Reads the mask at `path`; errors name the spec key `keypoints.mask.path` and the file.
    pub fn from_path(path: impl AsRef<Path>) -> PluginResult<Self> {
        let path = path.as_ref();
        let fail = |message: String| PluginError::Param {
            key: format!("{PREFIX}.path"),
            message,
        };
        let img = image::ImageReader::open(path)
            .map_err(|e| fail(format!("cannot open {}: {e}", path.display())))?
            .with_guessed_format()
            .map_err(|e| fail(format!("cannot read {}: {e}", path.display())))?
            .decode()
            .map_err(|e| fail(format!("{} is not a readable PNG: {e}", path.display())))?;
        // 16 bits per channel keeps every non-zero value non-zero (8-bit conversion would round
        // a 16-bit value of 1 down to 0).
        let rgba = img.to_rgba16();
        let (w, h) = rgba.dimensions();
        let data = rgba
            .pixels()
            .map(|p| p.0[..3].iter().any(|&c| c != 0))
            .collect();
        let mask = Mask::from_raw(w, h, data)?;
        Ok(Self {
            path: path.to_path_buf(),
            mask,
        })
    }

    /// The mask as read.
    pub fn mask(&self) -> &Mask {
        &self.mask
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Mask>(
        NAME,
        "a PNG mask, non-zero colour = selected; its size must match the camera image",
        vec![ParamDoc::new(
            "path",
            "string, path to a PNG",
            "required",
            "the mask image (the spec loader resolves it against the spec's folder)",
        )],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            let path = p
                .str_opt("path")?
                .ok_or_else(|| p.invalid("path", "missing: the file mask source needs `path`"))?;
            p.finish()?;
            Ok(Box::new(FileMask::from_path(path)?))
        },
    )
}

impl MaskSource for FileMask {
    fn mask(&mut self, frame: &CameraFrame) -> PluginResult<Mask> {
        let (w, h) = (frame.rgb.width(), frame.rgb.height());
        if (self.mask.width(), self.mask.height()) != (w, h) {
            return Err(ShapeError {
                what: format!("mask file {}", self.path.display()),
                expected: format!("{w}×{h} (the camera image's size)"),
                actual: format!("{}×{}", self.mask.width(), self.mask.height()),
            }
            .into());
        }
        Ok(self.mask.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::frame;
    use skil_core::types::{DepthImage, Pixel};

    #[test]
    fn non_zero_pixels_are_selected_and_sizes_must_match() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mask.png");
        let mut img = image::RgbImage::new(4, 3);
        img.put_pixel(1, 0, image::Rgb([1, 0, 0]));
        img.put_pixel(3, 2, image::Rgb([0, 0, 255]));
        img.save(&path).unwrap();
        let r = Registry::new();
        crate::register(&r).unwrap();
        let params: toml::Table = format!("path = {:?}", path.display().to_string())
            .parse()
            .unwrap();
        let mut src = r.create::<kind::Mask>(NAME, &params).unwrap();
        let m = src
            .mask(&frame(4, 3, DepthImage::filled(4, 3, 1.0), None))
            .unwrap();
        assert_eq!(
            m.pixels().collect::<Vec<_>>(),
            vec![Pixel::new(1, 0), Pixel::new(3, 2)]
        );
        let e = src
            .mask(&frame(5, 3, DepthImage::filled(5, 3, 1.0), None))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("5×3 (the camera image's size)") && e.contains("got 4×3"),
            "{e}"
        );
    }

    #[test]
    fn missing_or_unreadable_files_name_the_key_and_path() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.png");
        let e = FileMask::from_path(&missing).unwrap_err().to_string();
        assert!(
            e.contains("keypoints.mask.path") && e.contains("nope.png"),
            "{e}"
        );
        let junk = dir.path().join("junk.png");
        std::fs::write(&junk, b"not a png").unwrap();
        let e = FileMask::from_path(&junk).unwrap_err().to_string();
        assert!(e.contains("junk.png"), "{e}");
        let r = Registry::new();
        crate::register(&r).unwrap();
        let e = r
            .create::<kind::Mask>(NAME, &toml::Table::new())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("keypoints.mask.path") && e.contains("missing"),
            "{e}"
        );
    }
}
