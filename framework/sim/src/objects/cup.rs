//! Cups: a hollow body (a ring of wall segments on a round bottom) and a C-shaped handle (a
//! ring of capsules), handle on the object's +x side.
//!
//! Frames: `body` (axis centre at mid height), `handle` (the outermost point of the handle's
//! arc, x pointing away from the cup), `rim` (the middle of the wall at the rim on the +y side,
//! x pointing radially outwards, so a gripper closing along x straddles the wall).

use std::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use super::params::{ParamReader, Range};
use super::{BodyKind, Category, ObjectBlueprint};
use crate::colour::Rgb;
use crate::error::{SimError, SimResult};
use crate::shape::PartShape;

/// Number of wall segments: enough that the polygon's flats are under 1 mm deep at 5 cm radius.
const WALL_SEGMENTS: usize = 24;
/// Number of capsules of the handle arc.
const HANDLE_SEGMENTS: usize = 8;
/// Room kept between the handle and the cup's rim and bottom, metres.
const HANDLE_CLEARANCE: f64 = 0.005;
/// Radial depth of the handle strap relative to its thickness (mug handles are flat straps).
const HANDLE_DEPTH: f64 = 1.8;

/// The cup category's ranges.
#[derive(Debug, Clone)]
pub struct Cup {
    radius: Range,
    height: Range,
    wall: Range,
    handle_radius: Range,
    handle_thickness: Range,
    handle_height: Range,
    colour: Option<[f64; 3]>,
}

impl Cup {
    pub(super) fn read(p: &mut ParamReader) -> SimResult<Self> {
        let c = Self {
            radius: p.range("radius", [0.035, 0.045], 0.015, 0.15)?,
            height: p.range("height", [0.08, 0.11], 0.03, 0.3)?,
            wall: p.range("wall", [0.004, 0.007], 0.002, 0.02)?,
            handle_radius: p.range("handle_radius", [0.022, 0.032], 0.01, 0.08)?,
            handle_thickness: p.range("handle_thickness", [0.007, 0.010], 0.003, 0.03)?,
            handle_height: p.range("handle_height", [0.45, 0.6], 0.2, 0.8)?,
            colour: p.colour("colour")?,
        };
        // `draw` shrinks the handle's radius to fit below the rim; in the smallest cup with
        // the thickest handle it must still have the smallest radius asked for (else it turns
        // inside out).
        let room = 0.5 * c.height.0 - c.handle_thickness.1 - HANDLE_CLEARANCE;
        if room < c.handle_radius.0 {
            return Err(SimError::spec(
                p.key_of("handle_radius"),
                format!(
                    "a handle of radius {} m and thickness up to {} m does not fit a cup of \
                     height down to {} m (needs height ≥ 2 × (radius + thickness + {HANDLE_CLEARANCE}) m)",
                    c.handle_radius.0, c.handle_thickness.1, c.height.0
                ),
            ));
        }
        Ok(c)
    }
}

fn at(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::translation(x, y, z)
}

impl Category for Cup {
    fn name(&self) -> &'static str {
        "cup"
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let r = self.radius.draw(rng);
        let h = self.height.draw(rng);
        let wall = self.wall.draw(rng);
        // The handle must fit below the rim and above the bottom.
        let ht = self.handle_thickness.draw(rng);
        let hr = self
            .handle_radius
            .draw(rng)
            .min(0.5 * h - ht - HANDLE_CLEARANCE);
        let hz = (self.handle_height.draw(rng) * h).clamp(hr + ht, h - hr - ht);
        let colour = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::random(rng),
        };

        let mut bp = ObjectBlueprint::new("cup");
        let body_part = bp.part("body", colour);
        let handle_part = bp.part("handle", colour);
        let b = bp.body("cup", BodyKind::Dynamic, Isometry3::identity(), 1100.0, 0.9);

        let bottom = wall.max(0.006);
        bp.collider(
            b,
            body_part,
            PartShape::Cylinder {
                radius: r,
                half_height: 0.5 * bottom,
            },
            at(0.0, 0.0, 0.5 * bottom),
        );
        // Tangential width from the outer radius, so neighbouring segments overlap at the inside
        // and leave no gap at the outside.
        let seg_width = 2.0 * r * (PI / WALL_SEGMENTS as f64).tan();
        let wall_h = h - bottom;
        for i in 0..WALL_SEGMENTS {
            let a = 2.0 * PI * i as f64 / WALL_SEGMENTS as f64;
            let c = r - 0.5 * wall;
            let pose = Isometry3::from_parts(
                Translation3::new(c * a.cos(), c * a.sin(), bottom + 0.5 * wall_h),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a),
            );
            bp.collider(
                b,
                body_part,
                PartShape::cuboid([wall, seg_width, wall_h]),
                pose,
            );
        }

        // The handle: a half circle in the xz plane whose ends sit in the wall.
        let centre = Point3::new(r - 0.5 * wall, 0.0, hz);
        let point = |k: usize| {
            let phi = -FRAC_PI_2 + PI * k as f64 / HANDLE_SEGMENTS as f64;
            centre + Vector3::new(hr * phi.cos(), 0.0, hr * phi.sin())
        };
        for k in 0..HANDLE_SEGMENTS {
            let (p0, p1) = (point(k), point(k + 1));
            let d = p1 - p0;
            let mid = p0 + 0.5 * d;
            // Segments run along their z; turn z onto the segment direction (a turn about y).
            let rot = UnitQuaternion::rotation_between(&Vector3::z(), &d)
                .unwrap_or_else(UnitQuaternion::identity);
            // Flat-sided segments (a strap, like most mug handles): finger pads meet a face, and
            // a face contact resists the cup twisting about the handle. A round rod would touch
            // the pads along one line, about which the cup would spin freely.
            bp.collider(
                b,
                handle_part,
                PartShape::cuboid([HANDLE_DEPTH * ht, ht, d.norm() + 0.5 * ht]),
                Isometry3::from_parts(Translation3::from(mid.coords), rot),
            );
        }

        bp.frame("body", b, at(0.0, 0.0, 0.5 * h));
        bp.frame("handle", b, at(centre.x + hr, 0.0, hz));
        bp.frame(
            "rim",
            b,
            Isometry3::from_parts(
                Translation3::new(0.0, r - 0.5 * wall, h),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2),
            ),
        );
        bp.footprint = [0.5 * (r + centre.x + hr + 0.5 * ht), r];
        bp.height = h;
        Ok(bp)
    }
}
