//! `sim-segmentation`: the simulator camera's per-pixel segment ids.

use std::collections::BTreeSet;

use skil_core::plugin::{
    MaskSource, ParamDoc, ParamReader, PluginError, PluginResult, Registry, kind,
};
use skil_core::types::{CameraFrame, Mask};
use toml::Value;

use crate::PREFIX;

const NAME: &str = "sim-segmentation";

/// What a [`SimSegmentation`] selects.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Selection {
    /// Segment ids (the simulator's numbers).
    Ids(BTreeSet<u16>),
    /// Object or `object.part` names, resolved per frame through [`CameraFrame::labels`]
    /// (ids can differ between scenes, names do not).
    Names(Vec<String>),
}

/// Selects the pixels of chosen simulator segments: by name (`objects = ["cup"]`, or
/// `"cup.handle"` for one part) or by id (`ids = [3, 4]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SimSegmentation {
    selection: Selection,
}

impl SimSegmentation {
    /// Selects the given segment ids.
    pub fn new(ids: impl IntoIterator<Item = u16>) -> Self {
        Self {
            selection: Selection::Ids(ids.into_iter().collect()),
        }
    }

    /// Selects the segments of the given object (or `object.part`) names.
    pub fn by_name(names: impl IntoIterator<Item = impl Into<String>>) -> Self {
        Self {
            selection: Selection::Names(names.into_iter().map(Into::into).collect()),
        }
    }

    /// What is selected.
    pub fn selection(&self) -> &Selection {
        &self.selection
    }

    /// The ids selected in `frame`.
    fn ids_in(&self, frame: &CameraFrame) -> PluginResult<BTreeSet<u16>> {
        match &self.selection {
            Selection::Ids(ids) => Ok(ids.clone()),
            Selection::Names(names) => {
                let Some(labels) = &frame.labels else {
                    return Err(PluginError::failed(
                        NAME,
                        "the camera frame has no segment labels, so object names cannot be \
                         resolved; give `ids` instead, or use a source that labels its frames",
                    ));
                };
                let mut ids = BTreeSet::new();
                for (i, name) in names.iter().enumerate() {
                    let found = labels.ids_of(name).map_err(|e| PluginError::Param {
                        key: format!("{PREFIX}.objects[{i}]"),
                        message: e.to_string(),
                    })?;
                    ids.extend(found);
                }
                Ok(ids)
            }
        }
    }
}

fn string_list(p: &ParamReader<'_>, key: &str, items: &[Value]) -> PluginResult<Vec<String>> {
    if items.is_empty() {
        return Err(p.invalid(key, "expected a non-empty array of object names"));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, v)| match v {
            Value::String(s) if !s.is_empty() => Ok(s.clone()),
            other => Err(p.invalid(
                &format!("{key}[{i}]"),
                format!("expected an object name such as \"cup\" or \"cup.handle\", found {other}"),
            )),
        })
        .collect()
}

pub(crate) fn register(registry: &Registry) -> PluginResult<()> {
    registry.register::<kind::Mask>(
        NAME,
        "pixels of named simulator objects/parts (or of segment ids)",
        vec![
            ParamDoc::new(
                "objects",
                "array of strings",
                "required unless `ids`",
                "objects (`cup`) or parts (`cup.handle`) to select",
            ),
            ParamDoc::new(
                "ids",
                "array of integers in 0..=65535",
                "required unless `objects`",
                "segment ids to select (0 is the background)",
            ),
        ],
        |params| {
            let mut p = ParamReader::new(params, PREFIX);
            let objects = p.value("objects").cloned();
            let ids = p.value("ids").cloned();
            let source = match (objects, ids) {
                (Some(_), Some(_)) => {
                    return Err(p.invalid("ids", "give either `objects` or `ids`, not both"));
                }
                (None, None) => {
                    return Err(p.invalid(
                        "objects",
                        "missing: give the objects to select, e.g. `objects = [\"cup\"]` \
                         (or segment `ids`)",
                    ));
                }
                (Some(Value::Array(items)), None) => {
                    SimSegmentation::by_name(string_list(&p, "objects", &items)?)
                }
                (Some(other), None) => {
                    return Err(p.invalid(
                        "objects",
                        format!("expected a non-empty array of object names, found {other}"),
                    ));
                }
                (None, Some(Value::Array(items))) if !items.is_empty() => SimSegmentation::new(
                    items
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
                ),
                (None, Some(other)) => {
                    return Err(p.invalid(
                        "ids",
                        format!("expected a non-empty array of integers, found {other}"),
                    ));
                }
            };
            p.finish()?;
            Ok(Box::new(source))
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
        let ids = self.ids_in(frame)?;
        let data: Vec<bool> = seg.as_slice().iter().map(|id| ids.contains(id)).collect();
        if !data.iter().any(|&b| b) {
            let present: BTreeSet<u16> = seg.as_slice().iter().copied().collect();
            let list =
                |s: &BTreeSet<u16>| s.iter().map(u16::to_string).collect::<Vec<_>>().join(", ");
            let what = match &self.selection {
                Selection::Names(n) => format!("{} (ids [{}])", n.join(", "), list(&ids)),
                Selection::Ids(_) => format!("the ids [{}]", list(&ids)),
            };
            return Err(PluginError::failed(
                NAME,
                format!(
                    "no pixel shows {what}: the mask is empty; ids in this frame: [{}]",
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
    fn selects_objects_and_parts_by_name() {
        use skil_core::types::{SegmentLabel, SegmentLabels};
        let seg = SegmentationImage::from_raw(3, 2, vec![0, 1, 2, 2, 3, 1]).unwrap();
        let mut f = frame(3, 2, DepthImage::filled(3, 2, 1.0), Some(seg));
        let label = |o: &str, p: &str| SegmentLabel {
            object: o.into(),
            part: p.into(),
        };
        f.labels = Some(std::sync::Arc::new(SegmentLabels::new(vec![
            label("table", "top"),
            label("cup", "body"),
            label("cup", "handle"),
        ])));
        let m = source("objects = [\"cup\"]").unwrap().mask(&f).unwrap();
        assert_eq!(m.pixels().count(), 3);
        let m = source("objects = [\"cup.handle\"]")
            .unwrap()
            .mask(&f)
            .unwrap();
        assert_eq!(m.pixels().collect::<Vec<_>>(), vec![Pixel::new(1, 1)]);
        let e = source("objects = [\"mug\"]")
            .unwrap()
            .mask(&f)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("objects[0]") && e.contains("known: table, cup"),
            "{e}"
        );
        f.labels = None;
        let e = source("objects = [\"cup\"]")
            .unwrap()
            .mask(&f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no segment labels"), "{e}");
    }

    #[test]
    fn bad_params_name_the_key() {
        for (toml, want) in [
            ("", "keypoints.mask.objects`: missing"),
            ("ids = []", "non-empty"),
            ("ids = [70000]", "keypoints.mask.ids[0]"),
            ("ids = [1, \"cup\"]", "keypoints.mask.ids[1]"),
            ("objects = [\"cup\"]\nids = [1]", "not both"),
            ("objects = [1]", "keypoints.mask.objects[0]"),
            ("ids = [1]\nid = 2", "keypoints.mask.id`"),
        ] {
            let e = source(toml).err().unwrap().to_string();
            assert!(e.contains(want), "{toml:?}: {e}");
        }
    }
}
