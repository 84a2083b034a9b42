//! `manual`: keypoints given in the task spec, as pixels or normalised image coordinates.

use skil_core::plugin::{
    KeypointProposer, ParamDoc, ParamReader, PluginError, PluginResult, Registry, kind,
};
use skil_core::types::{FeatureMap, Mask, Pixel};
use toml::Value;

use crate::{PREFIX, check_inputs};

const NAME: &str = "manual";

/// Where the manual keypoints are.
#[derive(Debug, Clone, PartialEq)]
pub enum ManualPoints {
    /// `pixels = [[u, v], ...]`: column and row.
    Pixels(Vec<(u64, u64)>),
    /// `normalized = [[x, y], ...]` in `[0, 1]`: `x` across the width, `y` down the height, so a
    /// spec stays valid when the camera resolution changes. Pixel `u = ⌊x · W⌋` (clamped to
    /// `W − 1`), likewise `v`.
    Normalized(Vec<(f64, f64)>),
}

/// Keypoints chosen by hand; the proposer checks that there are exactly N of them, all distinct,
/// inside the image and inside the mask.
#[derive(Debug, Clone, PartialEq)]
pub struct Manual {
    /// The points.
    pub points: ManualPoints,
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Proposer>(
        NAME,
        "keypoints given in the spec (pixels or normalised coordinates)",
        vec![
            ParamDoc::new(
                "pixels",
                "array of [u, v] integer pairs",
                "required unless `normalized`",
                "keypoint pixels, column then row",
            ),
            ParamDoc::new(
                "normalized",
                "array of [x, y] float pairs in [0, 1]",
                "required unless `pixels`",
                "keypoints as fractions of the image width and height",
            ),
        ],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            let pixels = p.value("pixels");
            let normalized = p.value("normalized");
            let points = match (pixels, normalized) {
                (Some(v), None) => ManualPoints::Pixels(
                    pairs(&p, "pixels", v)?
                        .into_iter()
                        .enumerate()
                        .map(|(i, (a, b))| match (a, b) {
                            (Value::Integer(u), Value::Integer(v)) if *u >= 0 && *v >= 0 => {
                                Ok((*u as u64, *v as u64))
                            }
                            _ => Err(p.invalid(
                                &format!("pixels[{i}]"),
                                format!("expected [u, v] with integers ≥ 0, found [{a}, {b}]"),
                            )),
                        })
                        .collect::<PluginResult<_>>()?,
                ),
                (None, Some(v)) => ManualPoints::Normalized(
                    pairs(&p, "normalized", v)?
                        .into_iter()
                        .enumerate()
                        .map(|(i, (a, b))| match (number(a), number(b)) {
                            (Some(x), Some(y))
                                if (0.0..=1.0).contains(&x) && (0.0..=1.0).contains(&y) =>
                            {
                                Ok((x, y))
                            }
                            _ => Err(p.invalid(
                                &format!("normalized[{i}]"),
                                format!("expected [x, y] with numbers in [0, 1], found [{a}, {b}]"),
                            )),
                        })
                        .collect::<PluginResult<_>>()?,
                ),
                (Some(_), Some(_)) => {
                    return Err(p.invalid("pixels", "give `pixels` or `normalized`, not both"));
                }
                (None, None) => {
                    return Err(p.invalid(
                        "pixels",
                        "missing: the manual proposer needs `pixels = [[u, v], ...]` or \
                         `normalized = [[x, y], ...]`",
                    ));
                }
            };
            p.finish()?;
            Ok(Box::new(Manual { points }))
        },
    )
}

fn number(v: &Value) -> Option<f64> {
    match v {
        Value::Float(x) => Some(*x),
        Value::Integer(i) => Some(*i as f64),
        _ => None,
    }
}

/// The `[a, b]` pairs of an array-of-pairs parameter.
fn pairs<'v>(
    p: &ParamReader<'_>,
    key: &str,
    v: &'v Value,
) -> PluginResult<Vec<(&'v Value, &'v Value)>> {
    let Value::Array(items) = v else {
        return Err(p.invalid(
            key,
            format!("expected an array of pairs, found {}", v.type_str()),
        ));
    };
    if items.is_empty() {
        return Err(p.invalid(key, "is empty: give one pair per keypoint"));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, item)| match item {
            Value::Array(pair) if pair.len() == 2 => Ok((&pair[0], &pair[1])),
            other => Err(p.invalid(
                &format!("{key}[{i}]"),
                format!("expected a pair [a, b], found {other}"),
            )),
        })
        .collect()
}

impl Manual {
    /// The points as pixels of a `w × h` image, or an error naming the offending entry.
    fn pixels(&self, w: u32, h: u32) -> PluginResult<Vec<Pixel>> {
        let outside = |key: String, u: u64, v: u64| PluginError::Param {
            key,
            message: format!("pixel ({u}, {v}) lies outside the {w}×{h} image"),
        };
        match &self.points {
            ManualPoints::Pixels(px) => px
                .iter()
                .enumerate()
                .map(|(i, &(u, v))| {
                    if u < w as u64 && v < h as u64 {
                        Ok(Pixel::new(u as u32, v as u32))
                    } else {
                        Err(outside(format!("{PREFIX}.pixels[{i}]"), u, v))
                    }
                })
                .collect(),
            ManualPoints::Normalized(xy) => Ok(xy
                .iter()
                .map(|&(x, y)| {
                    let to = |t: f64, n: u32| ((t * n as f64).floor() as u32).min(n - 1);
                    Pixel::new(to(x, w), to(y, h))
                })
                .collect()),
        }
    }

    fn key(&self) -> &'static str {
        match self.points {
            ManualPoints::Pixels(_) => "pixels",
            ManualPoints::Normalized(_) => "normalized",
        }
    }
}

impl KeypointProposer for Manual {
    fn propose(
        &mut self,
        features: &FeatureMap,
        mask: &Mask,
        count: usize,
        _seed: u64,
    ) -> PluginResult<Vec<Pixel>> {
        check_inputs(NAME, features, mask, count)?;
        let (w, h) = features.image_size();
        let px = self.pixels(w, h)?;
        let key = self.key();
        if px.len() != count {
            return Err(PluginError::Param {
                key: format!("{PREFIX}.{key}"),
                message: format!("gives {} keypoints but keypoints.count = {count}", px.len()),
            });
        }
        for (i, p) in px.iter().enumerate() {
            if let Some(j) = px[..i].iter().position(|q| q == p) {
                return Err(PluginError::Param {
                    key: format!("{PREFIX}.{key}[{i}]"),
                    message: format!("pixel ({}, {}) repeats {key}[{j}]", p.u, p.v),
                });
            }
            if !mask.get(*p) {
                return Err(PluginError::Param {
                    key: format!("{PREFIX}.{key}[{i}]"),
                    message: format!("pixel ({}, {}) is outside the mask", p.u, p.v),
                });
            }
        }
        Ok(px)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::{flat_features, mask};

    fn manual(toml: &str) -> PluginResult<Box<dyn KeypointProposer>> {
        let r = Registry::new();
        register(&r)?;
        r.create::<kind::Proposer>(NAME, &toml.parse().unwrap())
    }

    #[test]
    fn pixels_and_normalized_coordinates_map_to_the_expected_pixels() {
        let f = flat_features(10, 20);
        let m = mask(10, 20, |_, _| true);
        let px = manual("pixels = [[0, 0], [9, 19], [3, 4]]")
            .unwrap()
            .propose(&f, &m, 3, 0)
            .unwrap();
        assert_eq!(
            px,
            vec![Pixel::new(0, 0), Pixel::new(9, 19), Pixel::new(3, 4)]
        );
        // x = 0.55 of width 10 → column 5; y = 1.0 → last row 19; y = 0.26 of 20 → row 5.
        let px = manual("normalized = [[0.55, 1.0], [0, 0.26]]")
            .unwrap()
            .propose(&f, &m, 2, 0)
            .unwrap();
        assert_eq!(px, vec![Pixel::new(5, 19), Pixel::new(0, 5)]);
    }

    #[test]
    fn points_outside_the_image_or_mask_are_errors_naming_the_entry() {
        let f = flat_features(10, 10);
        let m = mask(10, 10, |u, _| u < 5);
        let e = manual("pixels = [[1, 1], [10, 2]]")
            .unwrap()
            .propose(&f, &m, 2, 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("keypoints.params.pixels[1]") && e.contains("outside the 10×10"),
            "{e}"
        );
        let e = manual("pixels = [[1, 1], [7, 2]]")
            .unwrap()
            .propose(&f, &m, 2, 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("pixels[1]") && e.contains("outside the mask"),
            "{e}"
        );
        let e = manual("pixels = [[1, 1], [1, 1]]")
            .unwrap()
            .propose(&f, &m, 2, 0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("repeats pixels[0]"), "{e}");
        let e = manual("pixels = [[1, 1]]")
            .unwrap()
            .propose(&f, &m, 2, 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("gives 1 keypoints but keypoints.count = 2"),
            "{e}"
        );
    }

    #[test]
    fn malformed_params_are_errors_naming_the_key() {
        for (toml, want) in [
            ("", "keypoints.params.pixels`: missing"),
            ("pixels = [[1, 2]]\nnormalized = [[0.1, 0.2]]", "not both"),
            ("pixels = [[1, -2]]", "pixels[0]"),
            ("pixels = [[1, 2, 3]]", "pixels[0]"),
            ("pixels = []", "is empty"),
            ("pixels = 3", "array of pairs"),
            ("normalized = [[0.5, 1.5]]", "normalized[0]"),
            ("pixels = [[1, 2]]\nextra = 1", "keypoints.params.extra"),
        ] {
            let e = manual(toml).err().unwrap().to_string();
            assert!(e.contains(want), "{toml:?}: {e}");
        }
    }
}
