//! The reference file: `reference.safetensors`, what `skil reference` writes and every later step
//! (matching, descriptor caches, training) reads.
//!
//! ```text
//! features       F32 [N, D]   the reference features r_i
//! pixels         U32 [N, 2]   (u, v) of each keypoint on the reference image
//! anchor_points  F64 [N, 3]   optional: each keypoint in its segment's body frame
//! __metadata__ { "skil": JSON }   format, version, backbone model and weights hash,
//!                                 image hash, image width and height, and with anchors the
//!                                 segment (object, part) of each
//! ```
//!
//! The metadata is one entry holding a JSON object with its keys in a fixed order (safetensors
//! keeps metadata in a `HashMap`, whose order would vary with more entries), so equal references
//! give byte-identical files. Files are written to a temporary name and renamed.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use nalgebra::Point3;

use super::{Anchor, GroundTruthAnchors, KeypointError, Reference};
use skil_core::plugin::BackboneId;
use skil_core::types::{Pixel, RgbImage, SegmentLabel};
use skil_dataset::{DatasetError, write_atomic};
use skil_tensor_io::{Dtype, TensorFile, TensorWriter};

/// The file name `skil reference` writes.
pub const REFERENCE_FILE: &str = "reference.safetensors";

/// `format` of a reference file.
const FORMAT: &str = "skil-reference";
/// The version this build writes and reads.
const VERSION: u32 = 1;
/// The one metadata key.
const META_KEY: &str = "skil";

/// Why a reference file could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum ReferenceFileError {
    /// The file could not be read.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// The file could not be written.
    #[error(transparent)]
    Write(#[from] DatasetError),
    /// The file is not a reference file of the version this build reads.
    #[error("{}: {message}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The file decodes, but its content is not a usable reference.
    #[error("{}: {source}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong with the reference.
        source: KeypointError,
    },
}

/// The JSON in the file's metadata. Field order is the serialised order.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Meta {
    format: String,
    version: u32,
    backbone_model: String,
    backbone_weights: String,
    image_hash: String,
    image_width: u32,
    image_height: u32,
    /// The segment of each ground-truth anchor (absent: the reference has no anchors).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    anchor_segments: Option<Vec<SegmentLabel>>,
}

/// The optional tensor of anchor points.
const ANCHOR_POINTS: &str = "anchor_points";

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Reference {
    /// Hex sha256 fingerprint of an image: its width, height and pixel bytes. `skil reference`
    /// stores it as the reference's image hash.
    pub fn hash_image(image: &RgbImage) -> String {
        let mut h = Sha256::new();
        h.update(image.width().to_le_bytes());
        h.update(image.height().to_le_bytes());
        h.update(image.as_slice());
        hex(&h.finalize())
    }

    /// Hex sha256 of everything the reference holds (backbone, image hash and size, pixels,
    /// features, anchors, source): two references have the same fingerprint exactly when they are
    /// equal. Descriptor caches are keyed by it.
    pub fn fingerprint(&self) -> String {
        let mut h = Sha256::new();
        h.update(FORMAT.as_bytes());
        for s in [
            &self.backbone().model,
            &self.backbone().weights,
            &self.image_hash().to_string(),
        ] {
            h.update((s.len() as u64).to_le_bytes());
            h.update(s.as_bytes());
        }
        let (w, hh) = self.image_size();
        h.update(w.to_le_bytes());
        h.update(hh.to_le_bytes());
        h.update((self.count() as u64).to_le_bytes());
        h.update((self.dim() as u64).to_le_bytes());
        for p in self.pixels() {
            h.update(p.u.to_le_bytes());
            h.update(p.v.to_le_bytes());
        }
        for x in self.features() {
            h.update(x.to_le_bytes());
        }
        // References without anchors, matched, keep the fingerprint they had before anchors and
        // sources existed; ground-truth descriptors must never share a cache with matched ones.
        if self.source() != skil_core::spec::KeypointSource::Matched {
            h.update(self.source().as_str().as_bytes());
        }
        if let Some(anchors) = self.anchors() {
            for a in anchors.anchors() {
                for s in [&a.segment.object, &a.segment.part] {
                    h.update((s.len() as u64).to_le_bytes());
                    h.update(s.as_bytes());
                }
                for c in a.local.coords.iter() {
                    h.update(c.to_le_bytes());
                }
            }
        }
        hex(&h.finalize())
    }

    /// The reference as the bytes of a reference file (`path` only names it in errors).
    pub fn to_bytes(&self, path: &Path) -> Result<Vec<u8>, ReferenceFileError> {
        let format = |message: String| ReferenceFileError::Format {
            path: path.to_path_buf(),
            message,
        };
        let n = self.count();
        let pixels: Vec<u32> = self.pixels().iter().flat_map(|p| [p.u, p.v]).collect();
        let mut file = TensorWriter::new();
        file.push("features", &[n, self.dim()], self.features())
            .and_then(|f| f.push("pixels", &[n, 2], &pixels))
            .map_err(|e| format(format!("tensor layout: {e}")))?;
        if let Some(anchors) = self.anchors() {
            let points: Vec<f64> = anchors
                .anchors()
                .iter()
                .flat_map(|a| a.local.coords.iter().copied().collect::<Vec<_>>())
                .collect();
            file.push(ANCHOR_POINTS, &[n, 3], &points)
                .map_err(|e| format(format!("tensor layout: {e}")))?;
        }
        let (image_width, image_height) = self.image_size();
        let meta = Meta {
            format: FORMAT.into(),
            version: VERSION,
            backbone_model: self.backbone().model.clone(),
            backbone_weights: self.backbone().weights.clone(),
            image_hash: self.image_hash().to_string(),
            image_width,
            image_height,
            anchor_segments: self
                .anchors()
                .map(|a| a.anchors().iter().map(|a| a.segment.clone()).collect()),
        };
        let json = serde_json::to_string(&meta).map_err(|e| format(format!("metadata: {e}")))?;
        file.metadata(META_KEY, json);
        file.to_bytes()
            .map_err(|e| format(format!("safetensors: {e}")))
    }

    /// Decodes the bytes of a reference file (`path` only names it in errors).
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Self, ReferenceFileError> {
        let format = |message: String| ReferenceFileError::Format {
            path: path.to_path_buf(),
            message,
        };
        let file = TensorFile::parse(bytes).map_err(|e| format(e.to_string()))?;
        let json = file.metadata(META_KEY).ok_or_else(|| {
            format(format!(
                "no `{META_KEY}` metadata: not a reference file (write one with `skil reference`)"
            ))
        })?;
        let meta: Meta =
            serde_json::from_str(json).map_err(|e| format(format!("reference metadata: {e}")))?;
        if meta.format != FORMAT {
            return Err(format(format!(
                "`format` is \"{}\", expected \"{FORMAT}\"",
                meta.format
            )));
        }
        if meta.version != VERSION {
            return Err(format(format!(
                "reference format version {} is not the version {VERSION} this build reads; \
                 rebuild it with `skil reference`",
                meta.version
            )));
        }
        let tensor = |name: &str, dtype: Dtype| {
            file.expect_rank(name, dtype, 2)
                .map_err(|e| format(e.to_string()))
        };
        let shape = tensor("features", Dtype::F32)?.shape().to_vec();
        let (n, dim) = (shape[0], shape[1]);
        let pixels = tensor("pixels", Dtype::U32)?;
        if pixels.shape() != [n, 2] {
            return Err(format(format!(
                "tensor `pixels` is {:?}, expected [{n}, 2] (one (u, v) per feature row)",
                pixels.shape()
            )));
        }
        let floats: Vec<f32> = file
            .values("features", &[n, dim])
            .map_err(|e| format(e.to_string()))?;
        let coords: Vec<u32> = file
            .values("pixels", &[n, 2])
            .map_err(|e| format(e.to_string()))?;
        let pixels = coords
            .chunks_exact(2)
            .map(|c| Pixel::new(c[0], c[1]))
            .collect();
        let invalid = |source| ReferenceFileError::Invalid {
            path: path.to_path_buf(),
            source,
        };
        let reference = Reference::new(
            BackboneId {
                model: meta.backbone_model,
                weights: meta.backbone_weights,
            },
            meta.image_hash,
            (meta.image_width, meta.image_height),
            pixels,
            dim,
            floats,
        )
        .map_err(invalid)?;
        match (meta.anchor_segments, file.contains(ANCHOR_POINTS)) {
            (None, false) => Ok(reference),
            (Some(segments), true) => {
                let points: Vec<f64> = file
                    .values(ANCHOR_POINTS, &[segments.len(), 3])
                    .map_err(|e| format(e.to_string()))?;
                let anchors = segments
                    .into_iter()
                    .zip(points.chunks_exact(3))
                    .map(|(segment, p)| Anchor {
                        segment,
                        local: Point3::new(p[0], p[1], p[2]),
                    })
                    .collect();
                reference
                    .with_anchors(GroundTruthAnchors::new(anchors))
                    .map_err(invalid)
            }
            (segments, _) => Err(format(format!(
                "the anchors are incomplete: {} but {}",
                if segments.is_some() {
                    "the metadata names anchor segments"
                } else {
                    "the metadata names no anchor segments"
                },
                if file.contains(ANCHOR_POINTS) {
                    format!("tensor `{ANCHOR_POINTS}` exists")
                } else {
                    format!("tensor `{ANCHOR_POINTS}` is missing")
                }
            ))),
        }
    }

    /// Writes the reference to `path` (conventionally [`REFERENCE_FILE`]) atomically: a
    /// temporary file in the same folder, renamed over `path`.
    pub fn save(&self, path: &Path) -> Result<(), ReferenceFileError> {
        let bytes = self.to_bytes(path)?;
        write_atomic(path, &bytes)?;
        Ok(())
    }

    /// Reads a reference file. Whether its backbone fits the features it will be matched with is
    /// checked where it is used ([`Reference::check_backbone`]).
    pub fn load(path: &Path) -> Result<Self, ReferenceFileError> {
        let bytes = std::fs::read(path).map_err(|e| ReferenceFileError::Io {
            path: path.to_path_buf(),
            message: if e.kind() == std::io::ErrorKind::NotFound {
                format!("{e}: build the reference first with `skil reference SPEC`")
            } else {
                e.to_string()
            },
        })?;
        Self::from_bytes(&bytes, path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The reference the fixture holds.
    fn fixture_reference() -> Reference {
        Reference::new(
            BackboneId {
                model: "dinov2-small@224x224".into(),
                weights: "ab12".into(),
            },
            "cd34",
            (64, 48),
            vec![Pixel::new(3, 4), Pixel::new(60, 40), Pixel::new(0, 47)],
            2,
            vec![0.5, -1.25, 3.0e-8, f32::MAX, -0.0, 7.0],
        )
        .unwrap()
    }

    /// `tests/fixtures/reference_v1.safetensors` was written by `Reference::save` before
    /// reference files went through skil-tensor-io.
    #[test]
    fn a_reference_of_the_previous_writer_reads_and_rewrites_byte_for_byte() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/reference_v1.safetensors");
        let old = std::fs::read(&path).unwrap();
        let loaded = Reference::load(&path).unwrap();
        let want = fixture_reference();
        assert_eq!(loaded.fingerprint(), want.fingerprint());
        assert_eq!(loaded.pixels(), want.pixels());
        assert_eq!(
            loaded
                .features()
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>(),
            want.features()
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        );
        assert_eq!(want.to_bytes(&path).unwrap(), old);
    }

    #[test]
    fn a_reference_round_trips_through_its_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(REFERENCE_FILE);
        let r = fixture_reference();
        r.save(&path).unwrap();
        let back = Reference::load(&path).unwrap();
        assert_eq!(back.fingerprint(), r.fingerprint());
        assert_eq!(back.image_size(), (64, 48));
        assert_eq!(back.backbone(), r.backbone());
    }

    fn anchored() -> Reference {
        let anchors = (0..3)
            .map(|i| Anchor {
                segment: SegmentLabel {
                    object: "mouse".into(),
                    part: format!("part{i}"),
                },
                local: Point3::new(0.01 * i as f64, -0.02, 0.125),
            })
            .collect();
        fixture_reference()
            .with_anchors(GroundTruthAnchors::new(anchors))
            .unwrap()
    }

    #[test]
    fn anchors_round_trip_and_change_the_fingerprint() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(REFERENCE_FILE);
        let r = anchored();
        r.save(&path).unwrap();
        let back = Reference::load(&path).unwrap();
        assert_eq!(back.anchors(), r.anchors());
        assert_eq!(back.fingerprint(), r.fingerprint());
        assert_ne!(r.fingerprint(), fixture_reference().fingerprint());
        // Ground truth is keyed apart from matching, so their caches never mix.
        let gt = r
            .clone()
            .with_source(skil_core::spec::KeypointSource::GroundTruth)
            .unwrap();
        assert_ne!(gt.fingerprint(), r.fingerprint());
    }

    #[test]
    fn ground_truth_needs_anchors_and_anchors_one_per_keypoint() {
        let e = fixture_reference()
            .with_source(skil_core::spec::KeypointSource::GroundTruth)
            .unwrap_err();
        assert!(e.to_string().contains("no anchors"), "{e}");
        let one = GroundTruthAnchors::new(vec![anchored().anchors().unwrap().anchors()[0].clone()]);
        assert!(fixture_reference().with_anchors(one).is_err());
    }
}
