//! Distractor shapes of situations 1 and 3: a box, cylinder or sphere of random size and colour.
//! Frame: `body` (the solid's centre).

use nalgebra::Isometry3;
use rand_chacha::ChaCha8Rng;

use super::params::{ParamReader, Range};
use super::{BodyKind, Category, ObjectBlueprint};
use crate::colour::Rgb;
use crate::error::SimResult;
use crate::shape::PartShape;

/// A distractor category (`box`, `cylinder` or `sphere`) with its size range.
#[derive(Debug, Clone)]
pub struct Distractor {
    name: &'static str,
    size: Range,
    colour: Option<[f64; 3]>,
}

impl Distractor {
    pub(super) fn read(name: &str, p: &mut ParamReader) -> SimResult<Self> {
        let name = match name {
            "box" => "box",
            "cylinder" => "cylinder",
            _ => "sphere",
        };
        Ok(Self {
            name,
            // Edge length, diameter or height, metres.
            size: p.range("size", [0.03, 0.06], 0.005, 0.3)?,
            colour: p.colour("colour")?,
        })
    }
}

impl Category for Distractor {
    fn name(&self) -> &'static str {
        self.name
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let s = [
            self.size.draw(rng),
            self.size.draw(rng),
            self.size.draw(rng),
        ];
        let colour = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::random(rng),
        };
        let mut bp = ObjectBlueprint::new(self.name);
        let part = bp.part("body", colour);
        let b = bp.body("body", BodyKind::Dynamic, Isometry3::identity(), 500.0, 0.8);
        let (shape, half_height, footprint) = match self.name {
            "box" => (PartShape::cuboid(s), 0.5 * s[2], [0.5 * s[0], 0.5 * s[1]]),
            "cylinder" => (
                PartShape::Cylinder {
                    radius: 0.5 * s[0],
                    half_height: 0.5 * s[2],
                },
                0.5 * s[2],
                [0.5 * s[0]; 2],
            ),
            _ => (
                PartShape::Ball { radius: 0.5 * s[0] },
                0.5 * s[0],
                [0.5 * s[0]; 2],
            ),
        };
        bp.collider(
            b,
            part,
            shape,
            Isometry3::translation(0.0, 0.0, half_height),
        );
        bp.frame("body", b, Isometry3::translation(0.0, 0.0, half_height));
        bp.footprint = footprint;
        bp.height = 2.0 * half_height;
        Ok(bp)
    }
}
