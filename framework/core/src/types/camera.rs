//! Pinhole camera model and one captured RGB-D frame.

use nalgebra::{Isometry3, Point3, Vector3};

use super::{
    DepthImage, Pixel, RgbImage, SegmentLabels, SegmentPoses, SegmentationImage, ShapeError,
};

/// Pinhole intrinsics in pixels for an image of `width × height`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraIntrinsics {
    /// Focal length along u, in pixels.
    pub fx: f64,
    /// Focal length along v, in pixels.
    pub fy: f64,
    /// Principal point column, in pixels.
    pub cx: f64,
    /// Principal point row, in pixels.
    pub cy: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

impl CameraIntrinsics {
    /// Square pixels with the given vertical field of view (degrees) and the principal point at the
    /// image centre (pixel centres at integer coordinates, so `cx = (width − 1) / 2`).
    pub fn from_fov_y(width: u32, height: u32, fov_y_deg: f64) -> Self {
        let f = 0.5 * height as f64 / (0.5 * fov_y_deg.to_radians()).tan();
        Self {
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            width,
            height,
        }
    }

    /// Projects a point in the camera frame to continuous pixel coordinates `(u, v)`; `None` when the
    /// point is not in front of the camera.
    pub fn project(&self, p: &Point3<f64>) -> Option<(f64, f64)> {
        (p.z > 0.0).then(|| (self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy))
    }

    /// The camera-frame point at pixel `p` and depth `z` (metres along the optical axis).
    pub fn back_project(&self, p: Pixel, z: f64) -> Point3<f64> {
        Point3::new(
            (p.u as f64 - self.cx) * z / self.fx,
            (p.v as f64 - self.cy) * z / self.fy,
            z,
        )
    }

    /// Unit direction, in the camera frame, of the ray through continuous pixel `(u, v)`.
    pub fn ray_direction(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0).normalize()
    }
}

/// Where the camera sits: the pose of the camera frame (OpenCV axes) in the robot base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraExtrinsics {
    /// Maps camera-frame points to base-frame points.
    pub camera_to_base: Isometry3<f64>,
}

impl CameraExtrinsics {
    /// A camera at `eye` looking at `target`, with image-up as close to `up` as possible.
    ///
    /// Returns `None` when `eye == target` or the view direction is parallel to `up`.
    pub fn look_at(eye: Point3<f64>, target: Point3<f64>, up: Vector3<f64>) -> Option<Self> {
        let z = (target - eye).try_normalize(1e-12)?;
        // OpenCV axes: image-right = forward × up, image-down = forward × right.
        let x = z.cross(&up).try_normalize(1e-12)?;
        let y = z.cross(&x);
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, z]);
        Some(Self {
            camera_to_base: Isometry3::from_parts(
                eye.coords.into(),
                nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
            ),
        })
    }
}

/// One synchronised capture: colour, depth, optional segmentation, and the camera that took it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFrame {
    /// Colour image.
    pub rgb: RgbImage,
    /// Depth image of the same size, metres.
    pub depth: DepthImage,
    /// Per-pixel segment ids of the same size, when the source provides them (simulators do).
    pub segmentation: Option<SegmentationImage>,
    /// What the segmentation ids are (object and part names), when the source knows.
    pub labels: Option<std::sync::Arc<SegmentLabels>>,
    /// Where each segment's body is at capture time, when the source knows (simulators do):
    /// the ground truth that keypoint tracks are checked against.
    pub segment_poses: Option<SegmentPoses>,
    /// Intrinsics of the camera for this image size.
    pub intrinsics: CameraIntrinsics,
    /// Pose of the camera in the robot base frame.
    pub extrinsics: CameraExtrinsics,
    /// Capture time in seconds since the start of the episode.
    pub stamp: f64,
}

impl CameraFrame {
    /// Checks that the images and intrinsics all have one size.
    pub fn check(&self) -> Result<(), ShapeError> {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        let sizes = [
            ("rgb", self.rgb.width(), self.rgb.height()),
            ("depth", self.depth.width(), self.depth.height()),
        ];
        let seg = self
            .segmentation
            .as_ref()
            .map(|s| ("segmentation", s.width(), s.height()));
        for (name, sw, sh) in sizes.into_iter().chain(seg) {
            if (sw, sh) != (w, h) {
                return Err(ShapeError::new(
                    format!("CameraFrame.{name}"),
                    format!("{w}×{h} (the intrinsics' size)"),
                    format!("{sw}×{sh}"),
                ));
            }
        }
        Ok(())
    }

    /// The base-frame 3D point seen at pixel `p`, `None` where the depth has a hole.
    pub fn point_in_base(&self, p: Pixel) -> Option<Point3<f64>> {
        let z = self.depth.depth(p)? as f64;
        Some(
            self.extrinsics
                .camera_to_base
                .transform_point(&self.intrinsics.back_project(p, z)),
        )
    }

    /// Whether the camera sees the base-frame `point`: it projects inside the image, in front of
    /// the camera, and the depth seen at its pixel is not nearer than its own by more than
    /// `margin` metres (nothing hides it). A depth hole at the pixel counts as seen.
    pub fn sees(&self, point: &Point3<f64>, margin: f64) -> bool {
        let in_camera = self
            .extrinsics
            .camera_to_base
            .inverse_transform_point(point);
        let Some((u, v)) = self.intrinsics.project(&in_camera) else {
            return false;
        };
        let (w, h) = (
            f64::from(self.intrinsics.width),
            f64::from(self.intrinsics.height),
        );
        // Pixel centres sit at integers, so a pixel covers [u − 0.5, u + 0.5).
        if !(-0.5..w - 0.5).contains(&u) || !(-0.5..h - 0.5).contains(&v) {
            return false;
        }
        let pixel = Pixel::new(
            (u.round() as u32).min(self.intrinsics.width - 1),
            (v.round() as u32).min(self.intrinsics.height - 1),
        );
        match self.depth.depth(pixel) {
            Some(z) => f64::from(z) >= in_camera.z - margin,
            None => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fov_gives_expected_focal_length() {
        let k = CameraIntrinsics::from_fov_y(640, 480, 90.0);
        assert!((k.fy - 240.0).abs() < 1e-9);
        assert!((k.cx - 319.5).abs() < 1e-12);
    }

    #[test]
    fn look_at_points_optical_axis_at_target() {
        let e = CameraExtrinsics::look_at(
            Point3::new(1.0, 0.0, 1.0),
            Point3::new(0.0, 0.0, 0.0),
            Vector3::z(),
        )
        .unwrap();
        let axis = e.camera_to_base.rotation * Vector3::z();
        let want = Vector3::new(-1.0, 0.0, -1.0).normalize();
        assert!((axis - want).norm() < 1e-12);
        // Image "down" (camera +y) must point downwards in the world.
        assert!((e.camera_to_base.rotation * Vector3::y()).z < 0.0);
    }

    proptest! {
        #[test]
        fn back_projection_inverts_projection(u in 0u32..320, v in 0u32..240, z in 0.1f64..5.0) {
            let k = CameraIntrinsics::from_fov_y(320, 240, 60.0);
            let p = k.back_project(Pixel::new(u, v), z);
            let (pu, pv) = k.project(&p).unwrap();
            prop_assert!((pu - u as f64).abs() < 1e-9 && (pv - v as f64).abs() < 1e-9);
        }

        #[test]
        fn a_surface_point_is_seen_and_a_point_behind_it_is_not(
            u in 0u32..32, v in 0u32..24, z in 0.2f64..3.0, behind in 0.02f64..1.0,
        ) {
            let frame = CameraFrame {
                rgb: RgbImage::filled(32, 24, 0),
                depth: DepthImage::filled(32, 24, z as f32),
                segmentation: None,
                labels: None,
                segment_poses: None,
                intrinsics: CameraIntrinsics::from_fov_y(32, 24, 60.0),
                extrinsics: CameraExtrinsics::look_at(
                    Point3::new(0.3, -0.2, 1.0),
                    Point3::new(0.5, 0.0, 0.0),
                    Vector3::z(),
                )
                .unwrap(),
                stamp: 0.0,
            };
            let on_surface = frame.point_in_base(Pixel::new(u, v)).unwrap();
            prop_assert!(frame.sees(&on_surface, 0.01));
            // The same ray, `behind` metres further along the optical axis.
            let k = &frame.intrinsics;
            let far = frame
                .extrinsics
                .camera_to_base
                .transform_point(&k.back_project(Pixel::new(u, v), z + behind));
            prop_assert!(!frame.sees(&far, 0.01));
            prop_assert!(frame.sees(&far, behind + 0.01));
            // Behind the camera, nothing is seen.
            let behind_camera = frame
                .extrinsics
                .camera_to_base
                .transform_point(&Point3::new(0.0, 0.0, -1.0));
            prop_assert!(!frame.sees(&behind_camera, 10.0));
        }
    }
}
