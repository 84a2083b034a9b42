//! Rendering: a BVH over the items' bounding boxes, then one ray per pixel, rows in parallel.

use std::cell::Cell;

use glam::Vec3;
use parry3d::math::Pose;
use parry3d::partitioning::{Bvh, BvhBuildStrategy};
use parry3d::query::Ray;
use parry3d::shape::SharedShape;
use rayon::prelude::*;
use skil_core::types::{CameraFrame, DepthImage, RgbImage, SegmentationImage};

use super::{MAX_RANGE, RayCamera};
use crate::colour::Rgb;

/// One solid the camera can see.
#[derive(Clone)]
pub struct RenderItem {
    /// The shape (shared with its collider: cloning is a reference count).
    pub shape: SharedShape,
    /// Its pose in the base frame.
    pub pose: Pose,
    /// The segment id written where it is hit (an index into [`RenderScene::palette`]).
    pub segment: u16,
}

impl std::fmt::Debug for RenderItem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RenderItem")
            .field("shape", &self.shape.shape_type())
            .field("pose", &self.pose)
            .field("segment", &self.segment)
            .finish()
    }
}

/// What a camera renders: the solids and the colour of every segment id.
#[derive(Debug, Clone, Copy)]
pub struct RenderScene<'a> {
    /// The solids.
    pub items: &'a [RenderItem],
    /// Colour per segment id; index 0 is the background colour.
    pub palette: &'a [Rgb],
}

/// The closest hit of one ray.
#[derive(Clone, Copy)]
struct Hit {
    item: u32,
    toi: f32,
    normal: Vec3,
}

impl RayCamera {
    /// Renders `scene`. `noise_seed` seeds the depth corruption (when the camera has one), so a
    /// frame is reproducible from the episode seed and the frame number.
    pub fn render(&self, scene: &RenderScene<'_>, noise_seed: u64) -> CameraFrame {
        let (w, h) = (
            self.intrinsics.width as usize,
            self.intrinsics.height as usize,
        );
        let items = scene.items;
        // A fresh BVH per frame: building it over a few hundred boxes costs microseconds, and it
        // never goes stale (a physics broad phase holds enlarged boxes and is updated only when
        // the world steps).
        let bvh = Bvh::from_iter(
            BvhBuildStrategy::Binned,
            items
                .iter()
                .enumerate()
                .map(|(i, it)| (i, it.shape.compute_aabb(&it.pose))),
        );
        let inverse: Vec<Pose> = items.iter().map(|it| it.pose.inverse()).collect();
        let (origin, rot) = self.pose_f32();
        let light = Vec3::from(self.lighting.direction).normalize_or(Vec3::NEG_Z);
        let background = scene.palette.first().copied().unwrap_or(Rgb([0.0; 3]));

        let mut rgb = vec![0u8; w * h * 3];
        let mut depth = vec![0f32; w * h];
        let mut seg = vec![0u16; w * h];
        rgb.par_chunks_mut(w * 3)
            .zip(depth.par_chunks_mut(w))
            .zip(seg.par_chunks_mut(w))
            .enumerate()
            .for_each(|(v, ((rgb_row, depth_row), seg_row))| {
                for u in 0..w {
                    let d_cam = self.dirs[v * w + u];
                    let dir = rot * d_cam;
                    let hit = cast(&bvh, items, &inverse, origin, dir);
                    let (colour, z, id) = match hit {
                        Some(hit) => {
                            let it = &items[hit.item as usize];
                            let base = scene
                                .palette
                                .get(usize::from(it.segment))
                                .copied()
                                .unwrap_or(Rgb([1.0, 0.0, 1.0]));
                            // Shade the side facing the camera (a ray starting inside a solid
                            // reports the outward normal of the far side).
                            let n = if hit.normal.dot(dir) > 0.0 {
                                -hit.normal
                            } else {
                                hit.normal
                            };
                            let lambert = (-n.dot(light)).max(0.0);
                            let k = self.lighting.ambient + self.lighting.diffuse * lambert;
                            (base.0.map(|c| c * k), hit.toi * d_cam.z, it.segment)
                        }
                        None => (background.0, 0.0, 0),
                    };
                    rgb_row[3 * u..3 * u + 3].copy_from_slice(&Rgb(colour).to_u8());
                    depth_row[u] = z;
                    seg_row[u] = id;
                }
                if let Some(noise) = &self.noise {
                    noise.apply_row(depth_row, noise_seed, v);
                }
            });

        let (wu, hu) = (self.intrinsics.width, self.intrinsics.height);
        // The buffers were allocated with the intrinsics' size, so the shapes always match.
        let frame = (
            RgbImage::from_raw(wu, hu, rgb),
            DepthImage::from_raw(wu, hu, depth),
            SegmentationImage::from_raw(wu, hu, seg),
        );
        let (Ok(rgb), Ok(depth), Ok(seg)) = frame else {
            unreachable!("render buffers have the camera's size");
        };
        CameraFrame {
            rgb,
            depth,
            segmentation: Some(seg),
            labels: None,
            segment_poses: None,
            intrinsics: self.intrinsics,
            extrinsics: self.extrinsics,
            stamp: 0.0,
        }
    }
}

/// The closest hit of the ray `origin + t·dir` (unit `dir`) among `items`.
fn cast(bvh: &Bvh, items: &[RenderItem], inverse: &[Pose], origin: Vec3, dir: Vec3) -> Option<Hit> {
    let ray = Ray::new(origin, dir);
    let best: Cell<Option<Hit>> = Cell::new(None);
    let found = bvh.cast_ray(&ray, MAX_RANGE, |leaf, max_toi| {
        let i = leaf as usize;
        let inv = &inverse[i];
        let local = Ray::new(inv.transform_point(origin), inv.transform_vector(dir));
        let r = items[i]
            .shape
            .cast_local_ray_and_get_normal(&local, max_toi, true)?;
        let better = best.get().is_none_or(|b| r.time_of_impact < b.toi);
        if better {
            best.set(Some(Hit {
                item: leaf,
                toi: r.time_of_impact,
                normal: items[i].pose.rotation * r.normal,
            }));
        }
        Some(r.time_of_impact)
    });
    let (leaf, toi) = found?;
    match best.get() {
        Some(hit) if hit.item == leaf => Some(hit),
        // A tie the traversal resolved to another leaf than the closure saw last: recompute
        // that leaf's normal.
        _ => {
            let i = leaf as usize;
            let inv = &inverse[i];
            let local = Ray::new(inv.transform_point(origin), inv.transform_vector(dir));
            let r = items[i]
                .shape
                .cast_local_ray_and_get_normal(&local, toi + 1e-4, true)?;
            Some(Hit {
                item: leaf,
                toi,
                normal: items[i].pose.rotation * r.normal,
            })
        }
    }
}
