//! `sim-segmentation`: the simulator camera's per-pixel segment ids.

use std::collections::BTreeSet;

use skil_core::plugin::{
    MaskSource, ParamDoc, ParamReader, PluginError, PluginResult, Registry, kind,
};
use skil_core::types::{CameraFrame, Mask};
use toml::Value;

use crate::PREFIX;

const NAME: &str = "sim-segmentation";

/// Selects the pixels whose segment id is one of `ids`.
///
/// Ids are the simulator's numbers (body and part). Choosing objects by name (`objects =
/// ["cup"]`, as the task spec sketches) needs the simulator's name → id table, which the
/// simulator crate will pass in when it builds this source; until then a spec gives `ids`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimSegmentation {
    ids: BTreeSet<u16>,
}

impl SimSegmentation {
    /// Selects the given segment ids.
    pub fn new(ids: impl IntoIterator<Item = u16>) -> Self {
        Self {
            ids: ids.into_iter().collect(),
        }
    }

    /// The selected ids.
    pub fn ids(&self) -> &BTreeSet<u16> {
        &self.ids
    }
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Mask>(
        NAME,
        "pixels whose simulator segmentation id is in a list",
        vec![ParamDoc::new(
            "ids",
            "array of integers in 0..=65535",
            "required",
            "segment ids to select (0 is the background)",
        )],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            if p.value("objects").is_some() {
                return Err(p.invalid(
                    "objects",
                    "object names need the simulator's name → id table, which this build does \
                     not pass in yet; give the segment ids instead, e.g. `ids = [3, 4]`",
                ));
            }
            let ids = match p.value("ids") {
                None => return Err(p.invalid("ids", "missing: give the segment ids to select")),
                Some(Value::Array(items)) if !items.is_empty() => items
                    .iter()
                    .enumerate()
                    .map(|(i, v)| match v {
                        Value::Integer(n) if (0..=u16::MAX as i64).contains(n) => Ok(*n as u16),
                        other => Err(p.invalid(
                            &format!("ids[{i}]"),
                            format!("expected an integer in 0..=65535, found {other}"),
                        )),
                    })
                    .collect::<PluginResult<Vec<u16>>>()?,
                Some(other) => {
                    return Err(p.invalid(
                        "ids",
                        format!("expected a non-empty array of integers, found {other}"),
                    ));
                }
            };
            p.finish()?;
            Ok(Box::new(SimSegmentation::new(ids)))
        },
    )
}

impl MaskSource for SimSegmentation {
    fn mask(&mut self, frame: &CameraFrame) -> PluginResult<Mask> {
        frame.check()?;
        let Some(seg) = &frame.segmentation else {
            return Err(PluginError::failed(
                NAME,
                "the camera frame has no segmentation image (only simulator cameras provide one)",
            ));
        };
        let data: Vec<bool> = seg
            .as_slice()
            .iter()
            .map(|id| self.ids.contains(id))
            .collect();
        if !data.iter().any(|&b| b) {
            let present: BTreeSet<u16> = seg.as_slice().iter().copied().collect();
            let list =
                |s: &BTreeSet<u16>| s.iter().map(u16::to_string).collect::<Vec<_>>().join(", ");
            return Err(PluginError::failed(
                NAME,
                format!(
                    "no pixel has one of the ids [{}]; ids in this frame: [{}]",
                    list(&self.ids),
                    list(&present)
                ),
            ));
        }
        Ok(Mask::from_raw(seg.width(), seg.height(), data)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::frame;
    use skil_core::types::{DepthImage, Pixel, SegmentationImage};

    fn source(toml: &str) -> PluginResult<Box<dyn MaskSource>> {
        let r = Registry::new();
        crate::register(&r)?;
        r.create::<kind::Mask>(NAME, &toml.parse().unwrap())
    }

    #[test]
    fn selects_the_listed_ids() {
        let seg = SegmentationImage::from_raw(3, 2, vec![0, 3, 5, 5, 7, 3]).unwrap();
        let f = frame(3, 2, DepthImage::filled(3, 2, 1.0), Some(seg));
        let m = source("ids = [3, 5]").unwrap().mask(&f).unwrap();
        assert_eq!(
            m.pixels().collect::<Vec<_>>(),
            vec![
                Pixel::new(1, 0),
                Pixel::new(2, 0),
                Pixel::new(0, 1),
                Pixel::new(2, 1)
            ]
        );
        let e = source("ids = [9]")
            .unwrap()
            .mask(&f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("[9]") && e.contains("[0, 3, 5, 7]"), "{e}");
    }

    #[test]
    fn frames_without_or_with_mis_sized_segmentation_are_errors() {
        let f = frame(3, 2, DepthImage::filled(3, 2, 1.0), None);
        let e = source("ids = [1]")
            .unwrap()
            .mask(&f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no segmentation image"), "{e}");
        let seg = SegmentationImage::filled(2, 2, 1);
        let f = frame(3, 2, DepthImage::filled(3, 2, 1.0), Some(seg));
        let e = source("ids = [1]")
            .unwrap()
            .mask(&f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("CameraFrame.segmentation"), "{e}");
    }

    #[test]
    fn bad_params_name_the_key() {
        for (toml, want) in [
            ("", "keypoints.mask.ids`: missing"),
            ("ids = []", "non-empty"),
            ("ids = [70000]", "keypoints.mask.ids[0]"),
            ("ids = [1, \"cup\"]", "keypoints.mask.ids[1]"),
            ("objects = [\"cup\"]", "keypoints.mask.objects"),
            ("ids = [1]\nid = 2", "keypoints.mask.id`"),
        ] {
            let e = source(toml).err().unwrap().to_string();
            assert!(e.contains(want), "{toml:?}: {e}");
        }
    }
}
