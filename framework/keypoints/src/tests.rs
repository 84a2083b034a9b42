//! Checks of the keypoint math against hand computations and the literal formulation.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::naive::{cosine_map, match_naive, upsample_bilinear};
use super::*;
use skil_core::plugin::{BackboneId, FeatureExtractor, PluginError, PluginResult};
use skil_core::rng::SplitMix64;
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, FeatureMap, Pixel, RgbImage,
};
use skil_runtime::{Metrics, Perception};

fn backbone(model: &str) -> BackboneId {
    BackboneId {
        model: model.into(),
        weights: "00ff".into(),
    }
}

/// A random feature map whose cells share a common component, like real backbone features
/// (neighbouring DINOv2 patches are strongly correlated), plus independent noise.
fn random_map(
    rng: &mut SplitMix64,
    gh: usize,
    gw: usize,
    d: usize,
    size: (u32, u32),
) -> FeatureMap {
    let common: Vec<f32> = (0..d).map(|_| rng.signed_f32()).collect();
    let data = (0..gh * gw)
        .flat_map(|_| {
            common
                .iter()
                .map(|&c| 0.7 * c + rng.signed_f32())
                .collect::<Vec<_>>()
        })
        .collect();
    FeatureMap::new(gh, gw, d, 14, size, data).unwrap()
}

fn random_reference(rng: &mut SplitMix64, map: &FeatureMap, n: usize) -> Reference {
    let (w, h) = map.image_size();
    let pixels = (0..n)
        .map(|_| Pixel::new(rng.below(w.into()) as u32, rng.below(h.into()) as u32))
        .collect();
    // Perturb the sampled features so the references are not exactly on the map.
    let mut r = Reference::from_feature_map(map, pixels, backbone("test"), "img").unwrap();
    let perturbed: Vec<f32> = r
        .features()
        .iter()
        .map(|&x| x + 0.3 * rng.signed_f32())
        .collect();
    r = Reference::new(
        backbone("test"),
        "img",
        r.image_size(),
        r.pixels().to_vec(),
        map.dim(),
        perturbed,
    )
    .unwrap();
    r
}

// ---------------------------------------------------------------- bilinear upsampling

#[test]
fn upsampling_2x2_to_4x4_matches_the_align_corners_false_values() {
    // torch.nn.functional.interpolate(arange(4).view(1,1,2,2), size=4, mode="bilinear",
    // align_corners=False), worked out by hand: source coordinate (dst + 0.5) / 2 − 0.5,
    // clamped at 0, gives per-axis weights 0, 0.25, 0.75, 1 (columns) and rows scaled by 2.
    let f = FeatureMap::new(2, 2, 1, 14, (4, 4), vec![0.0, 1.0, 2.0, 3.0]).unwrap();
    let want = [
        0.0, 0.25, 0.75, 1.0, //
        0.5, 0.75, 1.25, 1.5, //
        1.5, 1.75, 2.25, 2.5, //
        2.0, 2.25, 2.75, 3.0,
    ];
    let got = upsample_bilinear(&f);
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-6, "pixel {i}: got {g}, want {w}");
    }
}

#[test]
fn upsampling_3_cells_to_7_pixels_matches_hand_computation() {
    // Scale 3/7: source x = (u + 0.5)·3/7 − 0.5 = −2/7 (clamped to 0), 1/7, 4/7, 1, 1 + 3/7,
    // 1 + 6/7, 2 + 2/7 (clamped to 2). Cell values 0, 10, 40.
    let f = FeatureMap::new(1, 3, 1, 14, (7, 1), vec![0.0, 10.0, 40.0]).unwrap();
    let want = [
        0.0,
        10.0 / 7.0,
        40.0 / 7.0,
        10.0,
        10.0 + 30.0 * 3.0 / 7.0,
        10.0 + 30.0 * 6.0 / 7.0,
        40.0,
    ];
    let got = upsample_bilinear(&f);
    for (u, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-5, "u = {u}: got {g}, want {w}");
    }
    // The per-axis taps the fast matcher uses say the same thing.
    let (rows, cols) = axis_taps(&f);
    assert_eq!(rows.len(), 1);
    let taps: Vec<f32> = cols
        .iter()
        .map(|t| t.w0() * [0.0, 10.0, 40.0][t.i0] + t.w1 * [0.0, 10.0, 40.0][t.i1])
        .collect();
    for (u, (g, w)) in taps.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-5, "tap u = {u}: got {g}, want {w}");
    }
}

// ---------------------------------------------------------------- cosine map and matching

/// Grid 1×2 with features [1, 0] and [0, 1] over a 4×1 image: the pixels see [1, 0],
/// [0.75, 0.25], [0.25, 0.75], [0, 1].
fn two_cell_map() -> FeatureMap {
    FeatureMap::new(1, 2, 2, 14, (4, 1), vec![1.0, 0.0, 0.0, 1.0]).unwrap()
}

#[test]
fn cosine_map_on_a_hand_made_map() {
    let f = two_cell_map();
    let r = Reference::new(
        backbone("test"),
        "img",
        (4, 1),
        vec![Pixel::new(0, 0), Pixel::new(3, 0)],
        2,
        vec![1.0, 1.0, 2.0, 0.0],
    )
    .unwrap();
    let s = |a: f64, b: f64| {
        // cos([a, b], [1, 1]) and cos([a, b], [1, 0])
        let n = (a * a + b * b).sqrt();
        [(a + b) / (n * 2f64.sqrt()), a / n]
    };
    let want: Vec<f64> = [(1.0, 0.0), (0.75, 0.25), (0.25, 0.75), (0.0, 1.0)]
        .iter()
        .flat_map(|&(a, b)| s(a, b))
        .collect();
    let naive = cosine_map(&upsample_bilinear(&f), 2, &r);
    let mut fast = Matcher::new();
    let fast0 = fast.similarity_map(&f, &backbone("test"), &r, 0).unwrap();
    let fast1 = fast.similarity_map(&f, &backbone("test"), &r, 1).unwrap();
    for p in 0..4 {
        for (i, fm) in [&fast0, &fast1].iter().enumerate() {
            let w = want[p * 2 + i];
            assert!((naive[p * 2 + i] - w).abs() < 1e-9, "naive p{p} i{i}");
            assert!(
                (fm[p] as f64 - w).abs() < 1e-6,
                "fast p{p} i{i}: {} vs {w}",
                fm[p]
            );
        }
    }
    // [1, 1] is best matched where the mix is most even: pixels 1 and 2 tie exactly, and the
    // first in row-major order wins. [2, 0] is best matched at pixel 0.
    for m in [
        fast.match_features(&f, &backbone("test"), &r).unwrap(),
        match_naive(&f, &backbone("test"), &r).unwrap(),
    ] {
        assert_eq!(m.pixels(), &[Pixel::new(1, 0), Pixel::new(0, 0)]);
        let (s1, s0) = (s(0.75, 0.25), s(1.0, 0.0));
        for (got, want) in m.similarity(0).iter().zip(s1) {
            assert!((*got as f64 - want).abs() < 1e-6);
        }
        for (got, want) in m.similarity(1).iter().zip(s0) {
            assert!((*got as f64 - want).abs() < 1e-6);
        }
    }
}

#[test]
fn a_zero_feature_has_similarity_zero_not_nan() {
    // Cells [1, 0] and [−1, 0] over a 3×1 image: pixel 1 sits exactly halfway, where the
    // interpolated feature is zero.
    let f = FeatureMap::new(1, 2, 2, 14, (3, 1), vec![1.0, 0.0, -1.0, 0.0]).unwrap();
    let r = Reference::new(
        backbone("t"),
        "i",
        (3, 1),
        vec![Pixel::new(0, 0)],
        2,
        vec![1.0, 0.5],
    )
    .unwrap();
    let map = Matcher::new()
        .similarity_map(&f, &backbone("t"), &r, 0)
        .unwrap();
    assert_eq!(map[1], 0.0);
    assert!(map[0] > 0.8 && map[2] < -0.8);
}

#[test]
fn fast_matcher_equals_the_full_upsample_formulation_on_random_maps() {
    let mut rng = SplitMix64::new(7);
    let cases = [
        (16, 16, 48, (224u32, 224u32), 20), // the benchmark's shape, smaller D
        (5, 7, 24, (83, 61), 6),            // non-square, non-integer scale
        (3, 3, 8, (40, 40), 9),
        (1, 4, 5, (9, 2), 3), // one grid row
        (16, 16, 384, (112, 112), 4),
    ];
    for (case, &(gh, gw, d, size, n)) in cases.iter().enumerate() {
        for rep in 0..3 {
            let map = random_map(&mut rng, gh, gw, d, size);
            let r = random_reference(&mut rng, &map, n);
            let id = backbone("test");
            let fast = Matcher::new().match_features(&map, &id, &r).unwrap();
            let naive = match_naive(&map, &id, &r).unwrap();
            assert_eq!(fast.pixels(), naive.pixels(), "case {case} rep {rep}");
            for (a, b) in fast
                .similarity_matrix()
                .iter()
                .zip(naive.similarity_matrix())
            {
                assert!((a - b).abs() < 1e-5, "case {case} rep {rep}: {a} vs {b}");
            }
            // The whole map, not only the maxima.
            let full = cosine_map(&upsample_bilinear(&map), d, &r);
            let mut m = Matcher::new();
            for i in 0..n {
                let ch = m.similarity_map(&map, &id, &r, i).unwrap();
                for (p, c) in ch.iter().enumerate() {
                    let want = full[p * n + i];
                    assert!(
                        (*c as f64 - want).abs() < 1e-5,
                        "case {case} rep {rep} ref {i} pixel {p}: {c} vs {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn matching_the_reference_image_itself_gives_similarity_one() {
    let mut rng = SplitMix64::new(11);
    let map = random_map(&mut rng, 8, 8, 32, (112, 112));
    let pixels: Vec<Pixel> = (0..10)
        .map(|_| Pixel::new(rng.below(112) as u32, rng.below(112) as u32))
        .collect();
    let r = Reference::from_feature_map(&map, pixels, backbone("t"), "i").unwrap();
    let m = Matcher::new()
        .match_features(&map, &backbone("t"), &r)
        .unwrap();
    for i in 0..10 {
        assert!((m.similarity(i)[i] - 1.0).abs() < 1e-5, "keypoint {i}");
    }
}

// ---------------------------------------------------------------- bad input

#[test]
fn features_of_another_backbone_or_weights_are_refused() {
    let mut rng = SplitMix64::new(3);
    let map = random_map(&mut rng, 4, 4, 8, (56, 56));
    let r = random_reference(&mut rng, &map, 3);
    let other_model = backbone("dinov2-vitb14");
    let err = Matcher::new()
        .match_features(&map, &other_model, &r)
        .unwrap_err();
    assert!(matches!(err, KeypointError::BackboneMismatch { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains("`test`") && msg.contains("`dinov2-vitb14`"),
        "{msg}"
    );
    let other_weights = BackboneId {
        model: "test".into(),
        weights: "beef".into(),
    };
    let msg = match_naive(&map, &other_weights, &r)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("weights 00ff") && msg.contains("weights beef"),
        "{msg}"
    );
}

#[test]
fn a_feature_dimension_mismatch_names_both_sizes() {
    let mut rng = SplitMix64::new(4);
    let map = random_map(&mut rng, 4, 4, 8, (56, 56));
    let r = random_reference(&mut rng, &map, 3);
    let other = random_map(&mut rng, 4, 4, 16, (56, 56));
    let msg = Matcher::new()
        .match_features(&other, &backbone("test"), &r)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("8 (the reference's)") && msg.contains("got 16"),
        "{msg}"
    );
}

#[test]
fn invalid_references_are_errors() {
    let id = backbone("t");
    let empty = Reference::new(id.clone(), "i", (4, 4), vec![], 2, vec![]).unwrap_err();
    assert!(empty.to_string().contains("no keypoints"));
    let ragged = Reference::new(
        id.clone(),
        "i",
        (4, 4),
        vec![Pixel::new(0, 0)],
        2,
        vec![1.0],
    )
    .unwrap_err();
    assert!(ragged.to_string().contains("1 × 2 = 2 values"), "{ragged}");
    let outside = Reference::new(
        id.clone(),
        "i",
        (4, 4),
        vec![Pixel::new(4, 0)],
        1,
        vec![1.0],
    )
    .unwrap_err();
    assert!(
        outside.to_string().contains("(4, 0) lies outside the 4×4"),
        "{outside}"
    );
    let zero = Reference::new(
        id.clone(),
        "i",
        (4, 4),
        vec![Pixel::new(0, 0)],
        2,
        vec![0.0; 2],
    )
    .unwrap_err();
    assert!(zero.to_string().contains("feature 0"), "{zero}");
    let map = FeatureMap::new(1, 1, 1, 14, (4, 4), vec![1.0]).unwrap();
    let outside = Reference::from_feature_map(&map, vec![Pixel::new(1, 9)], id, "i").unwrap_err();
    assert!(outside.to_string().contains("(1, 9)"), "{outside}");
}

// ---------------------------------------------------------------- depth and descriptors

/// A 4×4 camera, fx = fy = 100, principal point (1.5, 1.5), at (0.5, 0, 1) in the base frame
/// looking straight down: camera x = base x, camera y = base −y, camera z = base −z.
fn frame_with_depth(depth: Vec<f32>, stamp: f64) -> CameraFrame {
    let intrinsics = CameraIntrinsics {
        fx: 100.0,
        fy: 100.0,
        cx: 1.5,
        cy: 1.5,
        width: 4,
        height: 4,
    };
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
    CameraFrame {
        rgb: RgbImage::filled(4, 4, 0),
        depth: DepthImage::from_raw(4, 4, depth).unwrap(),
        segmentation: None,
        labels: None,
        segment_poses: None,
        intrinsics,
        extrinsics: CameraExtrinsics {
            camera_to_base: Isometry3::from_parts(Translation3::new(0.5, 0.0, 1.0), rotation),
        },
        stamp,
    }
}

fn one_match(p: Pixel) -> Matches {
    Matches::from_parts(vec![p], vec![0.5], (4, 4)).unwrap()
}

fn assert_close(a: Point3<f64>, b: Point3<f64>) {
    assert!((a - b).norm() < 1e-9, "{a} vs {b}");
}

#[test]
fn back_projection_with_a_known_camera() {
    let mut depth = vec![1.0; 16];
    depth[4 + 3] = 2.0; // pixel (3, 1)
    let frame = frame_with_depth(depth, 0.0);
    let d = Describer::new(DepthConfig::default())
        .describe(&frame, &one_match(Pixel::new(3, 1)))
        .unwrap();
    // Camera point ((3 − 1.5)·2/100, (1 − 1.5)·2/100, 2) = (0.03, −0.01, 2), then rotated by π
    // about x and offset by the camera position.
    assert_close(d.positions[0], Point3::new(0.53, 0.01, -1.0));
    assert_eq!(d.sources, vec![DepthSource::Measured]);
    assert_eq!(d.events.total(), 0);
    let token = d.descriptors.token(0);
    assert_eq!(token.len(), 4);
    assert_eq!(token[0], 0.5);
    for (t, w) in token[1..].iter().zip([0.53f32, 0.01, -1.0]) {
        assert!((t - w).abs() < 1e-6);
    }
}

#[test]
fn depth_holes_fall_back_to_window_median_then_previous_then_counted() {
    let px = Pixel::new(1, 1);
    let cam_point = |z: f64| {
        let iso = Isometry3::from_parts(
            Translation3::new(0.5, 0.0, 1.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        iso.transform_point(&Point3::new(-0.5 * z / 100.0, -0.5 * z / 100.0, z))
    };
    let mut describer = Describer::new(DepthConfig {
        window_radius: 1,
        max_depth: 3.0,
    });

    // Frame 0: a NaN at the pixel; its 3×3 window holds 0.9, 1.0, 1.1, 1.2, 5.0 (beyond
    // max_depth, ignored), 0 (hole) → median of [0.9, 1.0, 1.1, 1.2] = 1.05.
    let mut depth = vec![0.0; 16];
    depth[5] = f32::NAN;
    for (i, z) in [(0, 0.9), (1, 1.0), (2, 1.1), (4, 1.2), (6, 5.0), (8, 0.0)] {
        depth[i] = z;
    }
    let d = describer
        .describe(&frame_with_depth(depth, 0.0), &one_match(px))
        .unwrap();
    assert_eq!(d.sources, vec![DepthSource::WindowMedian]);
    assert_close(d.positions[0], cam_point(1.05f32 as f64));
    assert_eq!(d.events.window_median, 1);

    // Frame 1: nothing valid in the window (a far return at 4 m beyond max_depth, NaN, 0) → the
    // previous position.
    let mut depth = vec![0.0; 16];
    depth[5] = 4.0;
    depth[0] = f32::NAN;
    depth[15] = 1.0; // valid, but outside the window
    let d = describer
        .describe(&frame_with_depth(depth.clone(), 0.1), &one_match(px))
        .unwrap();
    assert_eq!(d.sources, vec![DepthSource::Previous]);
    assert_close(d.positions[0], cam_point(1.05f32 as f64));
    assert_eq!(
        d.events,
        DepthEvents {
            window_median: 0,
            previous: 1,
            widened: 0
        }
    );

    // A new episode (stamp back to 0) forgets the previous position: the widened window finds
    // the one valid depth at (3, 3).
    let d = describer
        .describe(&frame_with_depth(depth, 0.0), &one_match(px))
        .unwrap();
    assert_eq!(d.sources, vec![DepthSource::Widened]);
    assert_close(d.positions[0], cam_point(1.0));
    assert_eq!(d.events.widened, 1);

    // No valid depth anywhere and no previous position: a clear error.
    describer.reset();
    let err = describer
        .describe(&frame_with_depth(vec![0.0; 16], 0.0), &one_match(px))
        .unwrap_err();
    assert!(
        err.to_string().contains("keypoint 0 at pixel (1, 1)"),
        "{err}"
    );

    // The events reach the runtime's counters.
    let mut metrics = Metrics::default();
    DepthEvents {
        window_median: 2,
        previous: 1,
        widened: 0,
    }
    .record(&mut metrics);
    assert_eq!(metrics.counter(DepthEvents::WINDOW_MEDIAN), 2);
    assert_eq!(metrics.counter(DepthEvents::PREVIOUS), 1);
    assert_eq!(metrics.counter(DepthEvents::WIDENED), 0);
}

#[test]
fn matches_of_another_image_size_are_refused() {
    let frame = frame_with_depth(vec![1.0; 16], 0.0);
    let m = Matches::from_parts(vec![Pixel::new(0, 0)], vec![1.0], (8, 8)).unwrap();
    let err = Describer::default().describe(&frame, &m).unwrap_err();
    assert!(
        err.to_string().contains("4×4 (the camera frame's)"),
        "{err}"
    );
    let mut bad = frame;
    bad.depth = DepthImage::filled(3, 4, 1.0);
    let err = Describer::default()
        .describe(&bad, &one_match(Pixel::new(0, 0)))
        .unwrap_err();
    assert!(err.to_string().contains("CameraFrame.depth"), "{err}");
}

// ---------------------------------------------------------------- perception stage

/// A backbone whose feature per 2×2 patch is its mean colour plus a constant, cheap and exact.
struct ColourPatches {
    id: BackboneId,
    out_size: Option<(u32, u32)>,
}

impl FeatureExtractor for ColourPatches {
    fn backbone_id(&self) -> BackboneId {
        self.id.clone()
    }
    fn feature_dim(&self) -> usize {
        4
    }
    fn extract(&mut self, image: &RgbImage) -> PluginResult<FeatureMap> {
        let (w, h) = (image.width() as usize / 2, image.height() as usize / 2);
        let mut data = Vec::new();
        for gy in 0..h {
            for gx in 0..w {
                let mut f = [0.0f32; 4];
                for (dy, dx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                    let c = image.rgb(Pixel::new((2 * gx + dx) as u32, (2 * gy + dy) as u32));
                    for k in 0..3 {
                        f[k] += c[k] as f32 / 4.0;
                    }
                }
                f[3] = 10.0;
                data.extend(f);
            }
        }
        let size = self.out_size.unwrap_or((image.width(), image.height()));
        Ok(FeatureMap::new(h, w, 4, 2, size, data)?)
    }
}

#[test]
fn perception_stage_finds_a_coloured_patch_and_counts_holes() {
    let mut frame = frame_with_depth(vec![1.0; 16], 0.0);
    // A red 2×2 patch at the bottom right.
    for (u, v) in [(2, 2), (3, 2), (2, 3), (3, 3)] {
        let i = frame.rgb.index(Pixel::new(u, v));
        frame.rgb.as_mut_slice()[i] = 255;
    }
    let mut extractor = ColourPatches {
        id: backbone("colour"),
        out_size: None,
    };
    let map = extractor.extract(&frame.rgb).unwrap();
    let reference = Reference::from_feature_map(
        &map,
        vec![Pixel::new(3, 3), Pixel::new(0, 0)],
        backbone("colour"),
        "ref",
    )
    .unwrap();
    let mut stage = KeypointPerception::new(
        Box::new(extractor),
        reference.clone(),
        DepthConfig::default(),
    )
    .unwrap();
    let d = stage.perceive(&frame).unwrap();
    assert_eq!((d.count(), d.token_dim()), (2, 5));
    let last = stage.last().unwrap();
    // The red reference lands on the only pixel that sees the red cell alone (3, 3); the black
    // one ties on every pixel that sees only black cells and the first, (0, 0), wins.
    assert_eq!(last.matches.pixels(), &[Pixel::new(3, 3), Pixel::new(0, 0)]);
    assert!((last.matches.similarity(0)[0] - 1.0).abs() < 1e-6);
    assert_eq!(stage.events().total(), 0);

    // Holes everywhere but (1, 1) and (2, 2): both keypoints are filled from their 5×5 window.
    let mut z = vec![0.0; 16];
    z[5] = 1.0;
    z[10] = 1.0;
    frame.depth = DepthImage::from_raw(4, 4, z).unwrap();
    frame.stamp = 0.1;
    stage.perceive(&frame).unwrap();
    let sources = &stage.last().unwrap().described.sources;
    assert_eq!(
        sources,
        &[DepthSource::WindowMedian, DepthSource::WindowMedian]
    );
    let events = stage.take_events();
    assert_eq!(
        events,
        DepthEvents {
            window_median: 2,
            previous: 0,
            widened: 0
        }
    );
    assert_eq!(stage.events().total(), 0);

    // Another backbone is refused when the stage is built.
    let other = ColourPatches {
        id: backbone("other"),
        out_size: None,
    };
    let err = KeypointPerception::new(Box::new(other), reference.clone(), DepthConfig::default())
        .unwrap_err();
    assert!(matches!(err, KeypointError::BackboneMismatch { .. }));

    // A backbone that describes another image size is an error naming it.
    let wrong = ColourPatches {
        id: backbone("colour"),
        out_size: Some((8, 8)),
    };
    let mut stage =
        KeypointPerception::new(Box::new(wrong), reference, DepthConfig::default()).unwrap();
    let err = stage.perceive(&frame).unwrap_err();
    assert!(matches!(err, PluginError::Shape(_)));
    assert!(err.to_string().contains("backbone `colour`"), "{err}");
}
