use glam::Vec3;
use nalgebra::{Point3, Vector3};
use parry3d::math::Pose;
use parry3d::shape::SharedShape;
use skil_core::types::{CameraExtrinsics, CameraIntrinsics, Pixel};

use super::*;
use crate::colour::Rgb;

/// A 2 m table slab whose top surface is z = 0, and a 0.2 m cube resting on it at (0.1, -0.05).
fn scene() -> (Vec<RenderItem>, Vec<Rgb>) {
    let items = vec![
        RenderItem {
            shape: SharedShape::cuboid(1.0, 1.0, 0.02),
            pose: Pose::from_translation(Vec3::new(0.0, 0.0, -0.02)),
            segment: 1,
        },
        RenderItem {
            shape: SharedShape::cuboid(0.1, 0.1, 0.1),
            pose: Pose::new(Vec3::new(0.1, -0.05, 0.1), Vec3::new(0.0, 0.0, 0.4)),
            segment: 2,
        },
    ];
    let palette = vec![
        Rgb([0.9, 0.9, 0.9]),
        Rgb([0.6, 0.5, 0.4]),
        Rgb([0.2, 0.4, 0.8]),
    ];
    (items, palette)
}

fn camera(eye: [f64; 3], at: [f64; 3], w: u32, h: u32) -> RayCamera {
    let k = CameraIntrinsics::from_fov_y(w, h, 50.0);
    let e = CameraExtrinsics::look_at(Point3::from(eye), Point3::from(at), Vector3::x()).unwrap();
    RayCamera::new(k, e)
}

#[test]
fn depth_of_a_plane_and_a_box_top_is_analytic() {
    let (mut items, palette) = scene();
    items[1].pose = Pose::from_translation(Vec3::new(0.0, 0.0, 0.1));
    // Straight down from 1 m onto the box's centre (so none of its sides is visible): the table
    // is at depth 1, the box top (z = 0.2) at depth 0.8.
    let cam = camera([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 64, 48);
    let f = cam.render(
        &RenderScene {
            items: &items,
            palette: &palette,
        },
        0,
    );
    let (mut table, mut top) = (0, 0);
    for v in 0..48 {
        for u in 0..64 {
            let p = Pixel::new(u, v);
            let d = f.depth.depth(p).expect("the table fills the view");
            match f.segmentation.as_ref().unwrap().id(p) {
                1 => {
                    table += 1;
                    assert!((d - 1.0).abs() < 1e-3, "table depth {d} at {p:?}");
                }
                2 => {
                    top += 1;
                    assert!((d - 0.8).abs() < 1e-3, "box-top depth {d} at {p:?}");
                }
                id => panic!("unexpected id {id}"),
            }
        }
    }
    assert!(table > 1000 && top > 50, "table {table}, box {top} pixels");
}

#[test]
fn back_projection_lands_on_the_hit_surface() {
    let (items, palette) = scene();
    let cam = camera([0.9, 0.3, 0.7], [0.05, 0.0, 0.05], 96, 80);
    let f = cam.render(
        &RenderScene {
            items: &items,
            palette: &palette,
        },
        0,
    );
    let seg = f.segmentation.as_ref().unwrap();
    let mut checked = [0usize; 3];
    for v in 0..80 {
        for u in 0..96 {
            let p = Pixel::new(u, v);
            let Some(x) = f.point_in_base(p) else {
                continue;
            };
            let id = seg.id(p);
            let item = &items[usize::from(id) - 1];
            let q = Vec3::new(x.x as f32, x.y as f32, x.z as f32);
            let proj = item.shape.project_point(&item.pose, q, false);
            let dist = (proj.point - q).length();
            assert!(
                dist < 1e-3,
                "pixel {p:?} (id {id}) back-projects {dist} m off its surface"
            );
            checked[usize::from(id)] += 1;
        }
    }
    assert!(checked[1] > 500 && checked[2] > 200, "{checked:?}");
}

#[test]
fn segmentation_names_the_part_that_was_hit() {
    let (items, palette) = scene();
    let cam = camera([0.9, 0.3, 0.7], [0.05, 0.0, 0.05], 96, 80);
    let f = cam.render(
        &RenderScene {
            items: &items,
            palette: &palette,
        },
        0,
    );
    let seg = f.segmentation.as_ref().unwrap();
    // The cube's centre projects onto the cube, a table point far from it onto the table.
    let to_cam = f.extrinsics.camera_to_base.inverse();
    let pixel_of = |x: [f64; 3]| {
        let (u, v) = f.intrinsics.project(&(to_cam * Point3::from(x))).unwrap();
        Pixel::new(u.round() as u32, v.round() as u32)
    };
    assert_eq!(seg.id(pixel_of([0.1, -0.05, 0.1])), 2);
    assert_eq!(seg.id(pixel_of([-0.2, 0.3, 0.0])), 1);
    // The RGB there is the part's colour, shaded: between ambient and full colour.
    let c = f.rgb.rgb(pixel_of([0.1, -0.05, 0.2]));
    let full = palette[2].to_u8();
    for k in 0..3 {
        let lo = (f32::from(full[k]) * cam.lighting().ambient).floor() as u8;
        assert!(c[k] >= lo && c[k] <= full[k], "{c:?} vs {full:?}");
    }
}

#[test]
fn nothing_hit_is_background() {
    let (items, palette) = scene();
    // Looking up at the sky.
    let cam = camera([0.0, 0.0, 1.0], [0.0, 0.0, 2.0], 16, 12);
    let f = cam.render(
        &RenderScene {
            items: &items,
            palette: &palette,
        },
        0,
    );
    assert!(f.depth.as_slice().iter().all(|&d| d == 0.0));
    assert!(f.segmentation.unwrap().as_slice().iter().all(|&s| s == 0));
    assert!(f.rgb.as_slice().chunks(3).all(|c| c == palette[0].to_u8()));
}

#[test]
fn lambert_shading_separates_faces() {
    let (items, palette) = scene();
    let cam = camera([0.9, 0.3, 0.7], [0.05, 0.0, 0.05], 96, 80);
    let f = cam.render(
        &RenderScene {
            items: &items,
            palette: &palette,
        },
        0,
    );
    let seg = f.segmentation.as_ref().unwrap();
    let mut shades = std::collections::BTreeSet::new();
    for (i, &id) in seg.as_slice().iter().enumerate() {
        if id == 2 {
            shades.insert(f.rgb.as_slice()[3 * i + 2]);
        }
    }
    assert!(
        shades.len() >= 2,
        "the cube's visible faces get different shades: {shades:?}"
    );
}

#[test]
fn depth_noise_is_reproducible_and_drops_the_asked_fraction() {
    let (items, palette) = scene();
    let noise = DepthNoise {
        std: 0.002,
        dropout: 0.1,
    };
    let cam = camera([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], 64, 64).with_depth_noise(Some(noise));
    let s = RenderScene {
        items: &items,
        palette: &palette,
    };
    let a = cam.render(&s, 7);
    let b = cam.render(&s, 7);
    let c = cam.render(&s, 8);
    assert_eq!(a.depth, b.depth);
    assert_ne!(a.depth, c.depth);
    let holes = a.depth.as_slice().iter().filter(|&&d| d == 0.0).count();
    let frac = holes as f64 / 4096.0;
    assert!((0.07..0.13).contains(&frac), "dropout fraction {frac}");
    assert_eq!(
        a.rgb,
        cam.with_depth_noise(None).render(&s, 7).rgb,
        "noise touches depth only"
    );
}

#[test]
fn pngs_round_trip() {
    let (items, palette) = scene();
    let cam = camera([0.9, 0.3, 0.7], [0.05, 0.0, 0.05], 40, 30);
    let f = cam.render(
        &RenderScene {
            items: &items,
            palette: &palette,
        },
        0,
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("rgb.png");
    save_png(&f.rgb, &path).unwrap();
    let back = image::open(&path).unwrap().to_rgb8();
    assert_eq!(back.as_raw().as_slice(), f.rgb.as_slice());
    let depth = depth_colour_map(&f.depth);
    let seg = segmentation_colour_map(f.segmentation.as_ref().unwrap());
    save_png(&depth, &dir.path().join("depth.png")).unwrap();
    save_png(&seg, &dir.path().join("seg.png")).unwrap();
    // Background pixels are black in both maps; hit pixels are not.
    let i = f.depth.as_slice().iter().position(|&d| d > 0.0).unwrap();
    assert_ne!(&depth.as_slice()[3 * i..3 * i + 3], &[0, 0, 0]);
    assert_ne!(&seg.as_slice()[3 * i..3 * i + 3], &[0, 0, 0]);
    let err = save_png(&f.rgb, &dir.path().join("no/such/dir/x.png")).unwrap_err();
    assert!(err.to_string().contains("no/such/dir/x.png"), "{err}");
}
