//! Reading spec files and mapping byte offsets and key paths back to lines and columns.

use std::path::{Path, PathBuf};

use toml::de::{DeTable, DeValue};

use super::SpecError;

/// Largest spec file accepted. Task specs are a few kB; anything near this is a mistake (a dataset
/// or binary named by accident), and refusing it early keeps parsing cheap.
pub const MAX_SPEC_BYTES: u64 = 1 << 20;

/// One spec file's text.
#[derive(Debug, Clone)]
pub struct SourceFile {
    /// Path as given (or resolved from an `extends`).
    pub path: PathBuf,
    /// UTF-8 contents.
    pub text: String,
}

impl SourceFile {
    /// Reads `path`, refusing files over [`MAX_SPEC_BYTES`] and non-UTF-8 contents.
    pub fn read(path: &Path) -> Result<Self, SpecError> {
        let meta = std::fs::metadata(path)
            .map_err(|e| SpecError::file(path, format!("cannot read the file: {e}")))?;
        if !meta.is_file() {
            return Err(SpecError::file(path, "is not a file"));
        }
        if meta.len() > MAX_SPEC_BYTES {
            return Err(SpecError::file(
                path,
                format!(
                    "file is {} bytes, larger than the {} byte limit for a task spec",
                    meta.len(),
                    MAX_SPEC_BYTES
                ),
            ));
        }
        let bytes = std::fs::read(path)
            .map_err(|e| SpecError::file(path, format!("cannot read the file: {e}")))?;
        let text = String::from_utf8(bytes).map_err(|e| {
            SpecError::file(
                path,
                format!(
                    "not a TOML file: invalid UTF-8 at byte {}",
                    e.utf8_error().valid_up_to()
                ),
            )
        })?;
        Ok(Self {
            path: path.to_path_buf(),
            text,
        })
    }

    /// 1-based (line, column) of a byte offset; the column counts characters.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = &self.text[..floor_char_boundary(&self.text, offset)];
        let line = before.matches('\n').count() + 1;
        let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (line, col)
    }

    /// Parses the file into a table, turning TOML syntax errors into located [`SpecError`]s.
    pub fn parse(&self) -> Result<toml::Table, SpecError> {
        self.text.parse::<toml::Table>().map_err(|e| {
            let (line, column) = match e.span() {
                Some(span) => {
                    let (l, c) = self.line_col(span.start);
                    (Some(l), Some(c))
                }
                None => (None, None),
            };
            SpecError {
                file: self.path.clone(),
                key: None,
                line,
                column,
                message: format!("not valid TOML: {}", e.message().trim()),
            }
        })
    }

    /// The (line, column) of the key path `path` in this file, if this file sets it. Falls back
    /// to the longest prefix of the path that the file sets.
    pub fn locate(&self, path: &[KeySegment]) -> Option<(usize, usize)> {
        let root = DeTable::parse(&self.text).ok()?;
        let mut span = None;
        let mut table: Option<&DeTable> = Some(root.get_ref());
        let mut value: Option<&DeValue> = None;
        for seg in path {
            match seg {
                KeySegment::Key(k) => {
                    let t = match (table, value) {
                        (Some(t), _) => t,
                        (None, Some(DeValue::Table(t))) => t,
                        _ => break,
                    };
                    let Some((key, v)) = t.iter().find(|(key, _)| key.get_ref() == k) else {
                        break;
                    };
                    span = Some(key.span().start);
                    table = None;
                    value = Some(v.get_ref());
                }
                KeySegment::Index(i) => {
                    let Some(DeValue::Array(items)) = value else {
                        break;
                    };
                    let Some(item) = items.get(*i) else { break };
                    span = Some(item.span().start);
                    value = Some(item.get_ref());
                }
            }
        }
        span.map(|s| self.line_col(s))
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum KeySegment {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Formats a key path as `a.b[2].c`.
pub fn format_path(path: &[KeySegment]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            KeySegment::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            KeySegment::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Parses `a.b[2].c` into segments (keys containing `.` or `[` are not supported, which task specs
/// never need).
pub fn parse_path(path: &str) -> Vec<KeySegment> {
    let mut out = Vec::new();
    for part in path.split('.').filter(|p| !p.is_empty()) {
        let mut rest = part;
        if let Some(open) = rest.find('[') {
            out.push(KeySegment::Key(rest[..open].to_string()));
            rest = &rest[open..];
            while let Some(inner) = rest.strip_prefix('[') {
                let Some(close) = inner.find(']') else { break };
                if let Ok(i) = inner[..close].parse() {
                    out.push(KeySegment::Index(i));
                }
                rest = &inner[close + 1..];
            }
        } else {
            out.push(KeySegment::Key(rest.to_string()));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_nested_keys_and_array_items() {
        let f = SourceFile {
            path: "t.toml".into(),
            text: "[task]\nname = \"x\"\n\n[[scene.objects]]\nname = \"a\"\n[[scene.objects]]\nname = \"b\"\ncategory = 3\n".into(),
        };
        assert_eq!(f.locate(&parse_path("task.name")), Some((2, 1)));
        assert_eq!(
            f.locate(&parse_path("scene.objects[1].category")),
            Some((8, 1))
        );
        // A key the file lacks falls back to its deepest existing prefix.
        assert_eq!(f.locate(&parse_path("task.missing")), Some((1, 2)));
    }

    #[test]
    fn malformed_paths_do_not_panic() {
        for p in [
            "a[1]]",
            "a]",
            "a[",
            "[",
            "]",
            "a[x].b",
            "..",
            "a[99999999999999999999]",
        ] {
            let _ = parse_path(p);
        }
        assert_eq!(
            parse_path("a[1]]"),
            vec![KeySegment::Key("a".into()), KeySegment::Index(1)]
        );
    }

    #[test]
    fn path_round_trip() {
        let p = parse_path("scene.objects[1].position.x");
        assert_eq!(format_path(&p), "scene.objects[1].position.x");
    }

    #[test]
    fn syntax_error_has_line_and_column() {
        let f = SourceFile {
            path: "bad.toml".into(),
            text: "[task]\nname = \n".into(),
        };
        let e = f.parse().unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.starts_with("not valid TOML"), "{}", e.message);
    }
}
