//! Ground-truth keypoints: anchors on a reference frame, tracks on a moved frame, and the
//! descriptors `locate` builds from them.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::naive::{cosine_map, upsample_bilinear};
use super::*;
use skil_core::plugin::BackboneId;
use skil_core::rng::SplitMix64;
use skil_core::spec::KeypointSource;
use skil_core::types::{
    CameraExtrinsics, CameraFrame, CameraIntrinsics, DepthImage, FeatureMap, Pixel, RgbImage,
    SegmentLabel, SegmentLabels, SegmentPoses, SegmentationImage,
};

const W: u32 = 32;
const H: u32 = 32;

/// A camera 1 m above the table looking straight down (fx = fy = 100, centre (15.5, 15.5)):
/// a base-frame step of 1 cm in x is one pixel in u. Every pixel is segment 1 (`block.top`),
/// whose body stands at `block`; depth 1 m everywhere (the table plane z = 0).
fn frame(block: Isometry3<f64>) -> CameraFrame {
    let n = (W * H) as usize;
    CameraFrame {
        rgb: RgbImage::filled(W, H, 0),
        depth: DepthImage::from_raw(W, H, vec![1.0; n]).unwrap(),
        segmentation: Some(SegmentationImage::from_raw(W, H, vec![1; n]).unwrap()),
        labels: Some(Arc::new(SegmentLabels::new(vec![SegmentLabel {
            object: "block".into(),
            part: "top".into(),
        }]))),
        segment_poses: Some(SegmentPoses::new(vec![Some(block)])),
        intrinsics: CameraIntrinsics {
            fx: 100.0,
            fy: 100.0,
            cx: 15.5,
            cy: 15.5,
            width: W,
            height: H,
        },
        extrinsics: CameraExtrinsics {
            camera_to_base: Isometry3::from_parts(
                Translation3::new(0.5, 0.0, 1.0),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            ),
        },
        stamp: 0.0,
    }
}

fn id() -> BackboneId {
    BackboneId {
        model: "test".into(),
        weights: "00".into(),
    }
}

fn random_map(rng: &mut SplitMix64) -> FeatureMap {
    let (g, d) = (4, 6);
    let data = (0..g * g * d).map(|_| rng.signed_f32()).collect();
    FeatureMap::new(g, g, d, 8, (W, H), data).unwrap()
}

#[test]
fn tracks_move_with_their_segment_and_keep_the_matchers_similarity() {
    let mut rng = SplitMix64::new(7);
    let map = random_map(&mut rng);
    let start = Isometry3::new(Vector3::new(0.5, 0.0, 0.0), Vector3::zeros());
    let reference_frame = frame(start);
    let pixels = vec![Pixel::new(10, 12), Pixel::new(20, 5), Pixel::new(3, 28)];
    let anchors = GroundTruthAnchors::from_reference_frame(&pixels, &reference_frame).unwrap();
    let reference = Reference::from_feature_map(&map, pixels.clone(), id(), "img")
        .unwrap()
        .with_anchors(anchors)
        .unwrap()
        .with_source(KeypointSource::GroundTruth)
        .unwrap();

    // The block slides 3 cm along base x (3 pixels in u) and 2 cm along base y: the camera's y
    // axis is base −y, so 2 pixels up in v.
    let moved = frame(Isometry3::new(
        Vector3::new(0.53, 0.02, 0.0),
        Vector3::zeros(),
    ));
    let mut describer = Describer::new(DepthConfig::default());
    let located = locate(
        &mut Matcher::new(),
        &mut describer,
        &moved,
        &map,
        &id(),
        &reference,
    )
    .unwrap();
    let want: Vec<Pixel> = pixels
        .iter()
        .map(|p| Pixel::new(p.u + 3, p.v - 2))
        .collect();
    assert_eq!(located.matches.pixels(), want.as_slice());
    assert!(
        located
            .described
            .sources
            .iter()
            .all(|s| *s == DepthSource::GroundTruth)
    );
    // Positions are the reference points moved with the block, whatever depth says.
    for (p, r) in located.described.positions.iter().zip(&pixels) {
        let at_reference = reference_frame.point_in_base(*r).unwrap();
        let expect = at_reference + Vector3::new(0.03, 0.02, 0.0);
        assert!((p - expect).norm() < 1e-9, "{p} vs {expect}");
    }
    // Similarities are the literal cosine map's at the track's pixel.
    let cos = cosine_map(&upsample_bilinear(&map), map.dim(), &reference);
    let n = reference.count();
    for (i, p) in want.iter().enumerate() {
        for j in 0..n {
            let literal = cos[(p.v * W + p.u) as usize * n + j];
            let got = f64::from(located.matches.similarity(i)[j]);
            assert!(
                (got - literal).abs() < 1e-5,
                "s[{i}][{j}]: {got} vs {literal}"
            );
        }
    }
    let token = located.described.descriptors.token(0);
    let p0 = located.described.positions[0];
    assert!((f64::from(token[n]) - p0.x).abs() < 1e-6);
}

#[test]
fn anchors_refuse_frames_without_what_they_need() {
    let start = Isometry3::identity();
    let mut f = frame(start);
    f.segment_poses = None;
    let e = GroundTruthAnchors::from_reference_frame(&[Pixel::new(1, 1)], &f).unwrap_err();
    assert!(e.to_string().contains("segment poses"), "{e}");
    let mut f = frame(start);
    f.segmentation = Some(SegmentationImage::from_raw(W, H, vec![0; (W * H) as usize]).unwrap());
    let e = GroundTruthAnchors::from_reference_frame(&[Pixel::new(4, 5)], &f).unwrap_err();
    assert!(e.to_string().contains("keypoint 0 at pixel (4, 5)"), "{e}");
    assert!(e.to_string().contains("background"), "{e}");
    // A segment missing from a later frame is named.
    let anchors =
        GroundTruthAnchors::from_reference_frame(&[Pixel::new(4, 5)], &frame(start)).unwrap();
    let mut other = frame(start);
    other.labels = Some(Arc::new(SegmentLabels::new(vec![SegmentLabel {
        object: "cup".into(),
        part: "body".into(),
    }])));
    let e = anchors.positions(&other).unwrap_err();
    assert!(
        e.to_string().contains("`block.top` is not in this frame"),
        "{e}"
    );
    let _ = Point3::<f64>::origin();
}
