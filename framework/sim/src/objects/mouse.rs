//! Computer mice: a convex shell (the hull of points on a flattened, back-heavy half
//! ellipsoid) and a scroll wheel, front at +x.
//!
//! Frames: `shell` (the shell's centre), `wheel`.

use std::f64::consts::PI;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand_chacha::ChaCha8Rng;

use super::params::{ParamReader, Range};
use super::{BodyKind, Category, ObjectBlueprint};
use crate::colour::Rgb;
use crate::error::SimResult;
use crate::shape::PartShape;

/// Height of the flat foot under the shell, metres.
const FOOT: f64 = 0.002;

/// The mouse category's ranges.
#[derive(Debug, Clone)]
pub struct Mouse {
    length: Range,
    width: Range,
    height: Range,
    hump: Range,
    colour: Option<[f64; 3]>,
}

impl Mouse {
    pub(super) fn read(p: &mut ParamReader) -> SimResult<Self> {
        Ok(Self {
            length: p.range("length", [0.095, 0.12], 0.05, 0.2)?,
            width: p.range("width", [0.055, 0.066], 0.03, 0.075)?,
            height: p.range("height", [0.032, 0.042], 0.015, 0.07)?,
            hump: p.range("hump", [0.1, 0.3], 0.0, 0.6)?,
            colour: p.colour("colour")?,
        })
    }
}

impl Category for Mouse {
    fn name(&self) -> &'static str {
        "mouse"
    }

    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint> {
        let (l, w, h) = (
            self.length.draw(rng),
            self.width.draw(rng),
            self.height.draw(rng),
        );
        // How far behind the centre the highest point sits, as a fraction of the half length.
        let hump = self.hump.draw(rng);
        let colour = match self.colour {
            Some(c) => Rgb::from_f64(c),
            None => Rgb::random(rng),
        };
        let wheel_colour = Rgb([0.15, 0.15, 0.17]);

        let mut bp = ObjectBlueprint::new("mouse");
        let shell = bp.part("shell", colour);
        let wheel = bp.part("wheel", wheel_colour);
        let b = bp.body(
            "mouse",
            BodyKind::Dynamic,
            Isometry3::identity(),
            650.0,
            1.0,
        );

        // Points of the upper half of an ellipsoid, squashed towards the front, plus the base
        // outline; the hull of these is a smooth-looking shell.
        let mut points = Vec::new();
        let (az_n, el_n) = (20, 6);
        for j in 0..=el_n {
            let el = 0.5 * PI * j as f64 / el_n as f64;
            for i in 0..az_n {
                let az = 2.0 * PI * i as f64 / az_n as f64;
                let x = 0.5 * l * el.cos() * az.cos();
                // Narrower towards the front (+x), like a real mouse.
                let taper = 1.0 - 0.15 * (x / (0.5 * l)).max(0.0);
                let y = 0.5 * w * el.cos() * az.sin() * taper;
                // The top is highest behind the centre.
                let bump = 1.0 - hump * ((x / (0.5 * l)) + hump).powi(2) * 0.5;
                let z = FOOT + (h - FOOT) * el.sin() * bump.clamp(0.5, 1.0);
                points.push([x, y, z]);
                if j == el_n {
                    break;
                }
            }
        }
        bp.collider(
            b,
            shell,
            PartShape::ConvexHull { points },
            Isometry3::identity(),
        );
        // The mouse stands on a thin flat foot: a box on the table gives rapier a steady
        // four-point contact, where the hull's many-sided base made it creep (≈1 cm/s).
        bp.collider(
            b,
            shell,
            PartShape::cuboid([0.8 * l, 0.7 * w, FOOT]),
            Isometry3::translation(0.0, 0.0, 0.5 * FOOT),
        );

        let wheel_r = (0.22 * w).min(0.3 * h);
        let wheel_x = 0.22 * l;
        let wheel_pose = Isometry3::from_parts(
            Translation3::new(wheel_x, 0.0, 0.8 * h),
            // The wheel turns about y: its cylinder axis (z) onto y.
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.5 * PI),
        );
        bp.collider(
            b,
            wheel,
            PartShape::Cylinder {
                radius: wheel_r,
                half_height: 0.0035,
            },
            wheel_pose,
        );
        bp.frame("shell", b, Isometry3::translation(0.0, 0.0, 0.5 * h));
        bp.frame("wheel", b, Isometry3::translation(wheel_x, 0.0, 0.8 * h));
        bp.footprint = [0.5 * l, 0.5 * w];
        bp.height = h;
        Ok(bp)
    }
}
