//! The segmentation table: every (object, part) of a scene gets a `u16` id, which the camera
//! writes per pixel. Masks resolve names such as `objects = ["cup"]` (every part of the cup) or
//! `"cup.handle"` (one part) to ids through [`SegmentTable::ids_of`].

use crate::colour::Rgb;
use crate::error::{SimError, SimResult};

/// Id of pixels that hit nothing.
pub const BACKGROUND: u16 = 0;

/// What a segment belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SegmentKind {
    /// The table top.
    Table,
    /// A task object of `[scene.objects]`.
    Object,
    /// A distractor of situations 1 and 3.
    Distractor,
    /// A robot link.
    Robot,
}

/// One (object, part) of the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The id the camera writes (≥ 1).
    pub id: u16,
    /// Object name: a `[scene.objects]` name, `table`, `distractor_N` or `robot`.
    pub object: String,
    /// Part name within the object (for the robot: the link name).
    pub part: String,
    /// The part's colour.
    pub colour: Rgb,
    /// What it belongs to.
    pub kind: SegmentKind,
}

/// Every segment of a scene, ids `1..=len` in the order they were added.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SegmentTable {
    segments: Vec<Segment>,
}

impl SegmentTable {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds (object, part) and returns its id; an existing pair keeps its id (and colour).
    pub fn add(
        &mut self,
        object: &str,
        part: &str,
        colour: Rgb,
        kind: SegmentKind,
    ) -> SimResult<u16> {
        if let Some(id) = self.lookup(object, part) {
            return Ok(id);
        }
        let id = u16::try_from(self.segments.len() + 1)
            .map_err(|_| SimError::spec("scene", "more than 65535 object parts in one scene"))?;
        self.segments.push(Segment {
            id,
            object: object.to_string(),
            part: part.to_string(),
            colour,
            kind,
        });
        Ok(id)
    }

    /// The segment with `id`, `None` for the background or an unknown id.
    pub fn get(&self, id: u16) -> Option<&Segment> {
        self.segments.get(usize::from(id).checked_sub(1)?)
    }

    /// The id of (object, part).
    pub fn lookup(&self, object: &str, part: &str) -> Option<u16> {
        self.segments
            .iter()
            .find(|s| s.object == object && s.part == part)
            .map(|s| s.id)
    }

    /// The colour per id, index 0 being the background (`background`).
    pub fn palette(&self, background: Rgb) -> Vec<Rgb> {
        std::iter::once(background)
            .chain(self.segments.iter().map(|s| s.colour))
            .collect()
    }

    /// Every segment, in id order.
    pub fn iter(&self) -> impl Iterator<Item = &Segment> {
        self.segments.iter()
    }

    /// Number of segments.
    pub fn len(&self) -> usize {
        self.segments.len()
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.segments.is_empty()
    }

    /// The names of every id, for [`skil_core::types::CameraFrame::labels`].
    pub fn labels(&self) -> skil_core::types::SegmentLabels {
        skil_core::types::SegmentLabels::new(
            self.segments
                .iter()
                .map(|s| skil_core::types::SegmentLabel {
                    object: s.object.clone(),
                    part: s.part.clone(),
                })
                .collect(),
        )
    }

    /// The ids `name` selects: `object` (every part of it) or `object.part`
    /// ([`SegmentLabels::ids_of`](skil_core::types::SegmentLabels::ids_of) over this table).
    pub fn ids_of(&self, name: &str) -> SimResult<Vec<u16>> {
        use skil_core::types::UnknownSegment;
        self.labels().ids_of(name).map_err(|e| match e {
            UnknownSegment::Object { object, known } => {
                SimError::unknown("object", &object, known.iter().map(String::as_str))
            }
            UnknownSegment::Part { name, parts, .. } => {
                SimError::unknown("part", &name, parts.iter().map(String::as_str))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_to_ids() {
        let mut t = SegmentTable::new();
        let grey = Rgb([0.5; 3]);
        let table = t.add("table", "top", grey, SegmentKind::Table).unwrap();
        let body = t.add("cup", "body", grey, SegmentKind::Object).unwrap();
        let handle = t.add("cup", "handle", grey, SegmentKind::Object).unwrap();
        assert_eq!((table, body, handle), (1, 2, 3));
        assert_eq!(
            t.add("cup", "body", grey, SegmentKind::Object).unwrap(),
            body
        );
        assert_eq!(t.ids_of("cup").unwrap(), vec![2, 3]);
        assert_eq!(t.ids_of("cup.handle").unwrap(), vec![3]);
        assert_eq!(t.get(3).unwrap().part, "handle");
        assert!(t.get(BACKGROUND).is_none());
        let err = t.ids_of("cup.spout").unwrap_err().to_string();
        assert_eq!(err, "part `cup.spout` does not exist (known: body, handle)");
        let err = t.ids_of("mug").unwrap_err().to_string();
        assert_eq!(err, "object `mug` does not exist (known: table, cup)");
    }
}
