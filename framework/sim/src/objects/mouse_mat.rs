//! Mouse mats: a thin fixed slab. Frame: `mat` (the centre of its top surface).

use nalgebra::Isometry3;
use rand_chacha::ChaCha8Rng;

use super::params::{ParamReader, Range};
use super::{BodyKind, Category, ObjectBlueprint};
use crate::colour::Rgb;
use crate::error::SimResult;
use crate::shape::PartShape;

/// The mouse-mat category's ranges.
#[derive(Debug, Clone)]
pub struct MouseMat {
    length: Range,
    width: Range,
    thickness: Range,
    colour: Option<[f64; 3]>,
}

impl MouseMat {
    pub(super) fn read(p: &mut ParamReader) -> SimResult<Self> {
        Ok(Self {
            length: p.range("length", [0.20, 0.25], 0.08, 0.5)?,
            width: p.range("width", [0.17, 0.21], 0.08, 0.5)?,
            thickness: p.range("thickness", [0.003, 0.004], 0.001, 0.02)?,
            colour: p.colour("colour")?,
        })
    }
}

impl Category for MouseMat {
    fn name(&self) -> &'static str {
        "mouse_mat"
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let (l, w, t) = (
            self.length.draw(rng),
            self.width.draw(rng),
            self.thickness.draw(rng),
        );
        let colour = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::random(rng),
        };
        let mut bp = ObjectBlueprint::new("mouse_mat");
        let mat = bp.part("mat", colour);
        // Fixed: a mat lies still under a mouse being put on it, and a fixed body costs the
        // solver nothing.
        let b = bp.body("mat", BodyKind::Fixed, Isometry3::identity(), 300.0, 1.0);
        bp.collider(
            b,
            mat,
            PartShape::cuboid([l, w, t]),
            Isometry3::translation(0.0, 0.0, 0.5 * t),
        );
        bp.frame("mat", b, Isometry3::translation(0.0, 0.0, t));
        bp.footprint = [0.5 * l, 0.5 * w];
        bp.height = t;
        Ok(bp)
    }
}
