//! MetaWorld-style button boxes: a fixed housing with a round button on its −y face (towards a
//! robot in front of it), on a prismatic joint along +y with limits and a return spring.
//!
//! Frames: `box` (the housing's centre), `button` (the centre of the button's front face at
//! rest; it stays put while the button moves, so a press target does not run away). Joint:
//! `button` (0 at rest, `travel` pressed home).

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use super::params::{ParamReader, Range};
use super::{BodyKind, Category, JointBlueprint, JointKind, ObjectBlueprint, Spring};
use crate::colour::Rgb;
use crate::error::{SimError, SimResult};
use crate::shape::PartShape;

/// Clearance kept between the button's rim and the housing's edges, metres.
const BUTTON_MARGIN: f64 = 0.005;

/// The button-box category's ranges.
#[derive(Debug, Clone)]
pub struct ButtonBox {
    width: Range,
    depth: Range,
    height: Range,
    button_radius: Range,
    button_height: Range,
    protrusion: Range,
    stiffness: Range,
    colour: Option<[f64; 3]>,
}

impl ButtonBox {
    pub(super) fn read(p: &mut ParamReader) -> SimResult<Self> {
        let b = Self {
            width: p.range("width", [0.12, 0.14], 0.05, 0.4)?,
            depth: p.range("depth", [0.08, 0.10], 0.04, 0.3)?,
            height: p.range("height", [0.15, 0.18], 0.05, 0.4)?,
            button_radius: p.range("button_radius", [0.018, 0.022], 0.005, 0.05)?,
            button_height: p.range("button_height", [0.10, 0.12], 0.02, 0.35)?,
            protrusion: p.range("protrusion", [0.028, 0.034], 0.01, 0.08)?,
            stiffness: p.range("stiffness", [80.0, 120.0], 1.0, 5000.0)?,
            colour: p.colour("colour")?,
        };
        // Every draw must fit the largest button in the smallest housing, with the margin
        // `draw` keeps from the housing's edges.
        let (r, w, h) = (b.button_radius.1, b.width.0, b.height.0);
        if 2.0 * (r + BUTTON_MARGIN) > h || 2.0 * (r + BUTTON_MARGIN) > w {
            return Err(SimError::spec(
                p.key_of("button_radius"),
                format!(
                    "a button of radius up to {r} m does not fit a housing of width down to {w} m \
                     and height down to {h} m (both must be at least 2 × (radius + {BUTTON_MARGIN}) m)"
                ),
            ));
        }
        Ok(b)
    }
}

impl Category for ButtonBox {
    fn name(&self) -> &'static str {
        "button_box"
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let (bx, by, bz) = (
            self.width.draw(rng),
            self.depth.draw(rng),
            self.height.draw(rng),
        );
        let br = self.button_radius.draw(rng);
        // `read` guarantees low ≤ high; max/min (unlike clamp) cannot panic if it did not.
        let bh = self
            .button_height
            .draw(rng)
            .max(br + BUTTON_MARGIN)
            .min(bz - br - BUTTON_MARGIN);
        let pr = self.protrusion.draw(rng);
        let k = self.stiffness.draw(rng);
        let housing = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::random(rng),
        };
        let red = Rgb::from_hsv(rng_hue_near_red(rng), 0.85, 0.85);

        let mut bp = ObjectBlueprint::new("button_box");
        let box_part = bp.part("box", housing);
        let button_part = bp.part("button", red);
        let b = bp.body("box", BodyKind::Fixed, Isometry3::identity(), 500.0, 0.8);
        bp.collider(
            b,
            box_part,
            PartShape::cuboid([bx, by, bz]),
            Isometry3::translation(0.0, 0.0, 0.5 * bz),
        );

        // The button reaches 2 cm into the housing so it never leaves its hole when pressed.
        let front = -0.5 * by - pr;
        let length = pr + 0.02;
        let button = bp.body(
            "button",
            BodyKind::Dynamic,
            Isometry3::translation(0.0, front + 0.5 * length, bh),
            800.0,
            0.8,
        );
        bp.collider(
            button,
            button_part,
            PartShape::Cylinder {
                radius: br,
                half_height: 0.5 * length,
            },
            // The cylinder's axis (z) onto y.
            Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), FRAC_PI_2),
            ),
        );
        // Pressed home with 3 mm still showing.
        let travel = pr - 0.003;
        bp.joints.push(JointBlueprint {
            name: "button".into(),
            kind: JointKind::Prismatic,
            parent: b,
            child: button,
            anchor: Point3::new(0.0, front, bh),
            axis: Vector3::y_axis(),
            limits: [0.0, travel],
            initial: 0.0,
            spring: Some(Spring {
                rest: 0.0,
                stiffness: k,
                damping: 0.05 * k,
            }),
            friction: 0.0,
        });
        bp.frame("box", b, Isometry3::translation(0.0, 0.0, 0.5 * bz));
        bp.frame("button", b, Isometry3::translation(0.0, front, bh));
        bp.footprint = [0.5 * bx, 0.5 * by + pr];
        bp.height = bz;
        Ok(bp)
    }
}

/// A hue within 15° of red.
fn rng_hue_near_red(rng: &mut ChaCha8Rng) -> f64 {
    use rand::Rng;
    rng.random_range(-15.0..15.0)
}
