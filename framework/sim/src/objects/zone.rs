//! Zones: a flat coloured region of the table with no collision (a place target). Frame:
//! `zone` (its centre on the table).

use nalgebra::Isometry3;
use rand_chacha::ChaCha8Rng;

use super::params::ParamReader;
use super::{BodyKind, Category, ObjectBlueprint};
use crate::colour::Rgb;
use crate::error::SimResult;
use crate::shape::PartShape;

/// Height of the zone's visual slab: thin enough to be flat, thick enough that the camera never
/// confuses it with the table top under it.
const THICKNESS: f64 = 0.001;

/// The zone category's settings.
#[derive(Debug, Clone)]
pub struct Zone {
    size: [f64; 2],
    colour: Option<[f64; 3]>,
}

impl Zone {
    pub(super) fn read(p: &mut ParamReader) -> SimResult<Self> {
        Ok(Self {
            size: p.vec2("size", [0.12, 0.12], 0.01, 2.0)?,
            colour: p.colour("colour")?,
        })
    }
}

impl Category for Zone {
    fn name(&self) -> &'static str {
        "zone"
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let colour = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::random(rng),
        };
        let mut bp = ObjectBlueprint::new("zone");
        let zone = bp.part("zone", colour);
        let b = bp.body("zone", BodyKind::Fixed, Isometry3::identity(), 1.0, 0.0);
        bp.bodies[b].sensor = true;
        bp.collider(
            b,
            zone,
            PartShape::cuboid([self.size[0], self.size[1], THICKNESS]),
            Isometry3::translation(0.0, 0.0, 0.5 * THICKNESS),
        );
        bp.frame("zone", b, Isometry3::identity());
        bp.footprint = [0.5 * self.size[0], 0.5 * self.size[1]];
        bp.height = THICKNESS;
        Ok(bp)
    }
}
