//! Laptops (DexArt): a fixed base and a lid on a revolute joint along the back edge, with
//! limits and joint friction that holds the lid against gravity. The hinge is at +x (the far
//! side for a robot in front of it, at −x), so the lid's free edge faces the robot and opening
//! lifts it up and away.
//!
//! Frames: `base`, `hinge` (on the base), `lid` (the lid's centre) and `lid_edge` (the middle of
//! the lid's free edge), the last two moving with the lid. Joint: `lid` (0 closed, radians).

use nalgebra::{Isometry3, Point3, Vector3};
use rand_chacha::ChaCha8Rng;

use super::params::{ParamReader, Range};
use super::{BodyKind, Category, JointBlueprint, JointKind, ObjectBlueprint};
use crate::colour::Rgb;
use crate::error::SimResult;
use crate::shape::PartShape;

/// The laptop category's ranges.
#[derive(Debug, Clone)]
pub struct Laptop {
    depth: Range,
    width: Range,
    base_thickness: Range,
    lid_thickness: Range,
    open_limit: Range,
    start_angle: Range,
    colour: Option<[f64; 3]>,
}

impl Laptop {
    pub(super) fn read(p: &mut ParamReader) -> SimResult<Self> {
        Ok(Self {
            depth: p.range("depth", [0.20, 0.24], 0.08, 0.5)?,
            width: p.range("width", [0.28, 0.33], 0.1, 0.6)?,
            base_thickness: p.range("base_thickness", [0.015, 0.02], 0.005, 0.05)?,
            lid_thickness: p.range("lid_thickness", [0.006, 0.009], 0.003, 0.03)?,
            open_limit: p.range("open_limit", [1.75, 1.95], 0.5, 3.1)?,
            start_angle: p.range("start_angle", [0.30, 0.45], 0.0, 1.5)?,
            colour: p.colour("colour")?,
        })
    }
}

impl Category for Laptop {
    fn name(&self) -> &'static str {
        "laptop"
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let (d, w) = (self.depth.draw(rng), self.width.draw(rng));
        let (bt, lt) = (self.base_thickness.draw(rng), self.lid_thickness.draw(rng));
        let open = self.open_limit.draw(rng);
        let start = self.start_angle.draw(rng).min(open);
        let base_colour = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::from_hsv(
                rng_range(rng, 190.0, 250.0),
                rng_range(rng, 0.0, 0.25),
                rng_range(rng, 0.35, 0.8),
            ),
        };
        let lid_colour = Rgb(base_colour.0.map(|c| (c * 0.85).clamp(0.0, 1.0)));

        let mut bp = ObjectBlueprint::new("laptop");
        let base_part = bp.part("base", base_colour);
        let lid_part = bp.part("lid", lid_colour);
        let base = bp.body("base", BodyKind::Fixed, Isometry3::identity(), 800.0, 0.8);
        bp.collider(
            base,
            base_part,
            PartShape::cuboid([d, w, bt]),
            Isometry3::translation(0.0, 0.0, 0.5 * bt),
        );

        let hinge = Point3::new(0.5 * d, 0.0, bt);
        let ld = 0.98 * d;
        let density = 800.0;
        let lid = bp.body(
            "lid",
            BodyKind::Dynamic,
            Isometry3::translation(hinge.x, 0.0, hinge.z),
            density,
            0.9,
        );
        bp.collider(
            lid,
            lid_part,
            PartShape::cuboid([ld, 0.98 * w, lt]),
            Isometry3::translation(-0.5 * ld, 0.0, 0.5 * lt),
        );
        // Enough friction to hold the lid anywhere against gravity (its largest gravity torque,
        // lid horizontal, with a margin), as a real hinge does.
        let mass = density * ld * 0.98 * w * lt;
        let friction = 1.3 * mass * 9.81 * 0.5 * ld;
        bp.joints.push(JointBlueprint {
            name: "lid".into(),
            kind: JointKind::Revolute,
            parent: base,
            child: lid,
            anchor: hinge,
            // Positive rotation about +y lifts the free edge (at −x of the hinge).
            axis: Vector3::y_axis(),
            limits: [0.0, open],
            initial: start,
            spring: None,
            friction,
        });
        bp.frame("base", base, Isometry3::translation(0.0, 0.0, 0.5 * bt));
        bp.frame("hinge", base, Isometry3::translation(hinge.x, 0.0, hinge.z));
        bp.frame(
            "lid",
            lid,
            Isometry3::translation(hinge.x - 0.5 * ld, 0.0, bt + 0.5 * lt),
        );
        bp.frame(
            "lid_edge",
            lid,
            Isometry3::translation(hinge.x - ld, 0.0, bt + 0.5 * lt),
        );
        bp.footprint = [0.5 * d, 0.5 * w];
        bp.height = bt + lt;
        Ok(bp)
    }
}

fn rng_range(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    use rand::Rng;
    rng.random_range(lo..hi)
}
