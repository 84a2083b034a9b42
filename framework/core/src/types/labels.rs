//! [`SegmentLabels`]: what each id of a [`super::SegmentationImage`] is, so masks and checks can
//! name objects and parts (`"cup"`, `"cup.handle"`) instead of numbers.

/// One labelled segment: an object and one of its parts.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct SegmentLabel {
    /// Object name, e.g. `cup`, `table`, `robot`.
    pub object: String,
    /// Part within the object, e.g. `handle` (for a robot: the link name).
    pub part: String,
}

/// The names of segment ids `1..=len` (id 0 is the background).
#[derive(Debug, Clone, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct SegmentLabels {
    labels: Vec<SegmentLabel>,
}

impl SegmentLabels {
    /// Labels of ids `1..=labels.len()`, in order.
    pub fn new(labels: Vec<SegmentLabel>) -> Self {
        Self { labels }
    }

    /// The label of `id`; `None` for the background and unknown ids.
    pub fn get(&self, id: u16) -> Option<&SegmentLabel> {
        self.labels.get(usize::from(id).checked_sub(1)?)
    }

    /// Every label, in id order (the first is id 1).
    pub fn iter(&self) -> impl Iterator<Item = &SegmentLabel> {
        self.labels.iter()
    }

    /// Number of labelled ids.
    pub fn len(&self) -> usize {
        self.labels.len()
    }

    /// Whether no id is labelled.
    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// The ids `name` selects: `object` (all its parts) or `object.part`. The error names what
    /// is unknown and lists what exists.
    pub fn ids_of(&self, name: &str) -> Result<Vec<u16>, UnknownSegment> {
        let (object, part) = match name.split_once('.') {
            Some((o, p)) => (o, Some(p)),
            None => (name, None),
        };
        let of_object: Vec<(u16, &SegmentLabel)> = self
            .labels
            .iter()
            .enumerate()
            .filter(|(_, l)| l.object == object)
            .map(|(i, l)| (i as u16 + 1, l))
            .collect();
        if of_object.is_empty() {
            let mut known: Vec<String> = self.labels.iter().map(|l| l.object.clone()).collect();
            known.dedup();
            return Err(UnknownSegment::Object {
                object: object.to_string(),
                known,
            });
        }
        match part {
            None => Ok(of_object.iter().map(|(id, _)| *id).collect()),
            Some(p) => of_object
                .iter()
                .find(|(_, l)| l.part == p)
                .map(|(id, _)| vec![*id])
                .ok_or_else(|| UnknownSegment::Part {
                    name: name.to_string(),
                    object: object.to_string(),
                    parts: of_object.iter().map(|(_, l)| l.part.clone()).collect(),
                }),
        }
    }
}

/// A name [`SegmentLabels::ids_of`] does not know, with what exists instead.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum UnknownSegment {
    /// No segment belongs to the object.
    #[error("object `{object}` is not in the scene (known: {})", known.join(", "))]
    Object {
        /// The object asked for.
        object: String,
        /// The objects there are, in id order.
        known: Vec<String>,
    },
    /// The object has no such part.
    #[error("part `{name}` is not in the scene (parts of `{object}`: {})", parts.join(", "))]
    Part {
        /// The `object.part` asked for.
        name: String,
        /// The object.
        object: String,
        /// The object's parts, in id order.
        parts: Vec<String>,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label(object: &str, part: &str) -> SegmentLabel {
        SegmentLabel {
            object: object.into(),
            part: part.into(),
        }
    }

    #[test]
    fn names_resolve_to_ids_and_unknown_names_are_listed() {
        let l = SegmentLabels::new(vec![
            label("table", "top"),
            label("cup", "body"),
            label("cup", "handle"),
        ]);
        assert_eq!(l.ids_of("cup").unwrap(), vec![2, 3]);
        assert_eq!(l.ids_of("cup.handle").unwrap(), vec![3]);
        assert_eq!(l.get(1).unwrap().object, "table");
        assert!(l.get(0).is_none() && l.get(4).is_none());
        assert_eq!(
            l.ids_of("mug").unwrap_err().to_string(),
            "object `mug` is not in the scene (known: table, cup)"
        );
        assert_eq!(
            l.ids_of("cup.spout").unwrap_err().to_string(),
            "part `cup.spout` is not in the scene (parts of `cup`: body, handle)"
        );
    }
}
