//! Trackers against known motion: synthetic textures moved by exact sub-pixel shifts, features
//! that move with them, and a simulated-looking frame whose segment moves by a known pose.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use proptest::prelude::*;
use skil_core::plugin::{PointTracker, Registry, kind};
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, FeatureMap, Pixel, RgbImage,
    SegmentPoses, SegmentationImage, Tracks, Video,
};

use crate::{GroundTruthTracker, LucasKanade, LucasKanadeConfig};

const SIZE: u32 = 112;

/// A smooth texture (a sum of sinusoids of random direction, frequency and phase) seen moved by
/// `(dx, dy)` pixels: its value at `(x, y)` is the unmoved texture's at `(x − dx, y − dy)`,
/// computed from the formula, not by resampling.
fn texture(seed: u64, dx: f64, dy: f64) -> impl Fn(f64, f64) -> f64 {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let waves: Vec<(f64, f64, f64, f64)> = (0..8)
        .map(|_| {
            let angle = next() * std::f64::consts::TAU;
            let freq = 0.08 + 0.22 * next();
            (
                freq * angle.cos(),
                freq * angle.sin(),
                next() * std::f64::consts::TAU,
                0.5 + next(),
            )
        })
        .collect();
    move |x, y| {
        let (x, y) = (x - dx, y - dy);
        let s: f64 = waves
            .iter()
            .map(|(kx, ky, phase, amp)| amp * (kx * x + ky * y + phase).sin())
            .sum();
        // The sum's standard deviation is sqrt(Σ amp² / 2); scaled so that it is 0.2.
        let spread = (waves.iter().map(|w| w.3 * w.3).sum::<f64>() / 2.0).sqrt();
        0.5 + 0.2 * s / spread
    }
}

fn frame_from(f: impl Fn(f64, f64) -> f64) -> CameraFrame {
    let mut rgb = Vec::with_capacity((SIZE * SIZE * 3) as usize);
    for y in 0..SIZE {
        for x in 0..SIZE {
            let v = (f(f64::from(x), f64::from(y)).clamp(0.0, 1.0) * 255.0).round() as u8;
            rgb.extend([v, v, v]);
        }
    }
    CameraFrame {
        rgb: RgbImage::from_raw(SIZE, SIZE, rgb).unwrap(),
        depth: DepthImage::filled(SIZE, SIZE, 1.0),
        segmentation: None,
        labels: None,
        segment_poses: None,
        intrinsics: CameraIntrinsics::from_fov_y(SIZE, SIZE, 60.0),
        extrinsics: CameraExtrinsics {
            camera_to_base: Isometry3::identity(),
        },
        stamp: 0.0,
    }
}

fn no_features() -> LucasKanade {
    LucasKanade::new(LucasKanadeConfig {
        features: false,
        ..LucasKanadeConfig::default()
    })
}

fn track(tracker: &mut dyn PointTracker, frames: &[CameraFrame], queries: &[Pixel]) -> Tracks {
    tracker
        .track(
            &Video {
                frames,
                features: None,
            },
            queries,
        )
        .unwrap()
}

const QUERIES: [Pixel; 4] = [
    Pixel { u: 40, v: 40 },
    Pixel { u: 70, v: 45 },
    Pixel { u: 50, v: 72 },
    Pixel { u: 66, v: 66 },
];

#[test]
fn follows_a_sub_pixel_shift_of_a_texture() {
    let frames = [
        frame_from(texture(1, 0.0, 0.0)),
        frame_from(texture(1, 1.3, -0.7)),
        frame_from(texture(1, 2.1, -1.9)),
    ];
    let tracks = track(&mut no_features(), &frames, &QUERIES);
    assert_eq!((tracks.frames(), tracks.points()), (3, 4));
    for (i, q) in QUERIES.iter().enumerate() {
        let first = tracks.get(0, i);
        assert_eq!(
            (first.u, first.v, first.visible),
            (q.u as f32, q.v as f32, true)
        );
        for (t, (dx, dy)) in [(1, (1.3, -0.7)), (2, (2.1, -1.9))] {
            let p = tracks.get(t, i);
            let err = p.distance_to(q.u as f32 + dx, q.v as f32 + dy);
            assert!(
                p.visible && err < 0.05,
                "point {i} frame {t}: {p:?}, error {err}"
            );
        }
    }
}

#[test]
fn the_pyramid_follows_shifts_beyond_the_window() {
    // 9 px in one frame: more than the finest level's window radius (10 px) reaches reliably.
    let frames = [
        frame_from(texture(2, 0.0, 0.0)),
        frame_from(texture(2, 9.0, 4.5)),
    ];
    let tracks = track(&mut no_features(), &frames, &QUERIES);
    for (i, q) in QUERIES.iter().enumerate() {
        let p = tracks.get(1, i);
        let err = p.distance_to(q.u as f32 + 9.0, q.v as f32 + 4.5);
        assert!(p.visible && err < 0.1, "point {i}: {p:?}, error {err}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn any_small_shift_is_recovered(seed in 0u64..1000, dx in -3.0f64..3.0, dy in -3.0f64..3.0) {
        let frames = [frame_from(texture(seed, 0.0, 0.0)), frame_from(texture(seed, dx, dy))];
        let q = Pixel::new(56, 56);
        let tracks = track(&mut no_features(), &frames, &[q]);
        let p = tracks.get(1, 0);
        prop_assert!(p.visible, "{:?}", p);
        prop_assert!(p.distance_to(56.0 + dx as f32, 56.0 + dy as f32) < 0.1, "{:?}", p);
    }
}

#[test]
fn a_covered_point_is_lost_and_the_others_are_kept() {
    let moved = texture(3, 1.0, 0.5);
    let cover = texture(99, 0.0, 0.0);
    // Another texture over a 30 px square around query 0 in the second frame.
    let covered = move |x: f64, y: f64| {
        if (x - 41.0).abs() < 15.0 && (y - 40.5).abs() < 15.0 {
            cover(x, y)
        } else {
            moved(x, y)
        }
    };
    let frames = [frame_from(texture(3, 0.0, 0.0)), frame_from(covered)];
    let tracks = track(&mut no_features(), &frames, &QUERIES);
    assert!(!tracks.get(1, 0).visible, "{:?}", tracks.get(1, 0));
    for i in 1..4 {
        assert!(
            tracks.get(1, i).visible,
            "point {i}: {:?}",
            tracks.get(1, i)
        );
    }
}

#[test]
fn a_textureless_point_stays_while_its_window_is_unchanged() {
    let flat = |v: f64| move |_: f64, _: f64| v;
    let frames = [
        frame_from(flat(0.5)),
        frame_from(flat(0.5)),
        frame_from(flat(0.8)),
        frame_from(flat(0.5)),
    ];
    let tracks = track(&mut no_features(), &frames, &[Pixel::new(50, 50)]);
    let seen: Vec<bool> = (0..4).map(|t| tracks.get(t, 0).visible).collect();
    // Unchanged, then covered by something brighter, then back as in the first frame.
    assert_eq!(seen, [true, true, false, true]);
    assert!((0..4).all(|t| tracks.get(t, 0).distance_to(50.0, 50.0) < 1e-6));
}

/// Feature maps that move with the texture: cell `(r, c)` of a frame shifted by `(k, 0)` cells
/// holds the descriptor of cell `(r, c − k)` of the unshifted one (a one-hot code per cell);
/// `covered` cells hold a descriptor no other cell has.
fn moving_features(shift_cells: usize, covered: &[(usize, usize)]) -> FeatureMap {
    let grid = 16;
    let dim = grid * grid + 1;
    let mut data = vec![0.0f32; grid * grid * dim];
    for r in 0..grid {
        for c in 0..grid {
            let cell = &mut data[(r * grid + c) * dim..(r * grid + c + 1) * dim];
            if covered.contains(&(r, c)) {
                cell[dim - 1] = 1.0;
            } else {
                let source = c.saturating_sub(shift_cells);
                cell[r * grid + source] = 1.0;
            }
        }
    }
    FeatureMap::new(grid, grid, dim, 7, (SIZE, SIZE), data).unwrap()
}

#[test]
fn features_find_a_lost_point_again_and_lucas_kanade_refines_it() {
    // Query 0 sits at (40, 40): cell (5, 5) of the 7 px grid. Frame 1 covers it (the image
    // there is another texture and the feature there another code); frame 2 shows the whole
    // texture 28 px (4 cells) to the right, too far for frame-to-frame tracking from frame 1.
    let cover = texture(98, 0.0, 0.0);
    let base = texture(4, 0.0, 0.0);
    let covered = move |x: f64, y: f64| {
        if (x - 40.0).abs() < 12.0 && (y - 40.0).abs() < 12.0 {
            cover(x, y)
        } else {
            base(x, y)
        }
    };
    let frames = [
        frame_from(texture(4, 0.0, 0.0)),
        frame_from(covered),
        frame_from(texture(4, 28.0, 0.0)),
    ];
    let features = [
        moving_features(0, &[]),
        moving_features(0, &[(5, 5), (4, 5), (5, 4), (4, 4), (6, 6), (5, 6), (6, 5)]),
        moving_features(4, &[]),
    ];
    let mut lk = LucasKanade::new(LucasKanadeConfig::default());
    assert!(lk.needs_features());
    let q = Pixel::new(40, 40);
    let tracks = lk
        .track(
            &Video {
                frames: &frames,
                features: Some(&features),
            },
            &[q],
        )
        .unwrap();
    assert!(!tracks.get(1, 0).visible, "covered: {:?}", tracks.get(1, 0));
    let p = tracks.get(2, 0);
    assert!(p.visible, "{p:?}");
    assert!(
        p.distance_to(68.0, 40.0) < 0.1,
        "re-anchored at {p:?}, want (68, 40)"
    );
    // Without the feature maps it asks for, the tracker says what is missing.
    let err = lk
        .track(
            &Video {
                frames: &frames,
                features: None,
            },
            &[q],
        )
        .unwrap_err();
    assert!(
        err.to_string().contains("tracker.params.features = false"),
        "{err}"
    );
}

/// A 64² frame looking down the z axis at a plane 1 m away; segment 1 covers the left half and
/// has a body at `body_x` along x; segment 2 (right half) has none. Pixels in `near` see
/// something at 0.5 m.
fn scene(body_x: f64, near: &[(u32, u32)]) -> CameraFrame {
    let n = 64u32;
    let mut depth = vec![1.0f32; (n * n) as usize];
    for &(u, v) in near {
        depth[(v * n + u) as usize] = 0.5;
    }
    let seg: Vec<u16> = (0..n * n).map(|i| if i % n < 32 { 1 } else { 2 }).collect();
    let body = Isometry3::from_parts(
        Translation3::new(body_x, 0.0, 1.0),
        UnitQuaternion::identity(),
    );
    CameraFrame {
        rgb: RgbImage::filled(n, n, 128),
        depth: DepthImage::from_raw(n, n, depth).unwrap(),
        segmentation: Some(SegmentationImage::from_raw(n, n, seg).unwrap()),
        labels: None,
        segment_poses: Some(SegmentPoses::new(vec![Some(body), None])),
        intrinsics: CameraIntrinsics::from_fov_y(n, n, 90.0),
        extrinsics: CameraExtrinsics {
            camera_to_base: Isometry3::identity(),
        },
        stamp: 0.0,
    }
}

#[test]
fn ground_truth_moves_points_with_their_body_and_hides_covered_ones() {
    // fx = 32 px at 90° over 64 px: a 0.1 m move at 1 m is 3.2 px.
    let k = CameraIntrinsics::from_fov_y(64, 64, 90.0);
    let shift = k.fx * 0.1;
    let frames = [scene(0.0, &[]), scene(0.1, &[]), scene(0.1, &[(23, 20)])];
    let queries = [Pixel::new(20, 20), Pixel::new(50, 30)];
    let tracks = track(&mut GroundTruthTracker, &frames, &queries);
    let on_body = tracks.get(1, 0);
    assert!(
        (on_body.u as f64 - (20.0 + shift)).abs() < 1e-4,
        "{on_body:?}"
    );
    assert!((on_body.v - 20.0).abs() < 1e-4 && on_body.visible);
    let still = tracks.get(1, 1);
    assert!(
        still.distance_to(50.0, 30.0) < 1e-4 && still.visible,
        "{still:?}"
    );
    // Frame 2: something at 0.5 m over the moved point's pixel (23.2 rounds to 23).
    assert!(!tracks.get(2, 0).visible && tracks.get(2, 1).visible);
    let paths = GroundTruthTracker.trajectories(&frames, &queries).unwrap();
    assert!((paths[1][0] - paths[0][0] - nalgebra::Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-9);
    assert_eq!(paths[2][1], paths[0][1]);
    let bare = frame_from(texture(5, 0.0, 0.0));
    let err = GroundTruthTracker
        .track(
            &Video {
                frames: &[bare],
                features: None,
            },
            &queries,
        )
        .unwrap_err();
    assert!(err.to_string().contains("no segmentation"), "{err}");
    let _ = Point3::<f64>::origin();
}

#[test]
fn both_trackers_register_and_their_params_are_checked() {
    let r = Registry::new();
    crate::register(&r).unwrap();
    let ok: toml::Table = "window = 15\nlevels = 2\nsimilarity = 0.6".parse().unwrap();
    assert!(r.create::<kind::TrackerKind>("lucas-kanade", &ok).is_ok());
    for (bad, key) in [
        ("window = 14", "tracker.params.window"),
        ("levels = 0", "tracker.params.levels"),
        ("similarity = 2.0", "tracker.params.similarity"),
        ("windw = 15", "windw"),
    ] {
        let t: toml::Table = bad.parse().unwrap();
        let err = r
            .create::<kind::TrackerKind>("lucas-kanade", &t)
            .err()
            .unwrap();
        assert!(err.to_string().contains(key), "{bad}: {err}");
    }
    let none = toml::Table::new();
    assert!(r.create::<kind::TrackerKind>("ground-truth", &none).is_ok());
    let extra: toml::Table = "x = 1".parse().unwrap();
    assert!(
        r.create::<kind::TrackerKind>("ground-truth", &extra)
            .is_err()
    );
}
