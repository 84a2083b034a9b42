//! Loading a spec: read the file chain that `extends` names, merge it, deserialize the typed
//! sections, and locate every error in the file that set the offending key.

use std::path::{Path, PathBuf};

use toml::{Table, Value};

use super::overrides::OVERRIDE_PREFIX;
use super::source::{KeySegment, SourceFile, format_path};
use super::{SpecError, SpecErrors, SpecOverride, TaskSpec};

/// Longest `extends` chain accepted (far more than any real spec needs; it bounds the work of a
/// malicious or broken chain).
const MAX_EXTENDS_DEPTH: usize = 16;

/// The merged table of a spec and the sources it came from, most derived first: the first
/// `overrides` entries of `files` are `--set` overrides.
pub(crate) struct Merged {
    pub table: Table,
    pub files: Vec<SourceFile>,
    pub overrides: usize,
}

/// Merges `overrides` over the files of `merged`, in order; each becomes the most derived
/// source, so errors about its key are located in it.
pub(crate) fn apply_overrides(
    merged: &mut Merged,
    overrides: &[SpecOverride],
) -> Result<(), SpecError> {
    for o in overrides {
        let source = o.source();
        // Parsed for its errors' sake (a value TOML cannot read is named as the override); the
        // value then *replaces* the key, so an inline table drops the keys it does not list.
        source.parse()?;
        set_key(&mut merged.table, o.key(), o.value().clone());
        merged.files.insert(0, source);
        merged.overrides += 1;
    }
    Ok(())
}

/// Sets the dotted `key` of `table` to `value`, creating the tables on its way (and replacing
/// whatever non-table stood there).
fn set_key(table: &mut Table, key: &str, value: Value) {
    let mut segments: Vec<&str> = key.split('.').collect();
    let Some(last) = segments.pop() else {
        return;
    };
    let mut at = table;
    for seg in segments {
        let entry = at
            .entry(seg.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        if !entry.is_table() {
            *entry = Value::Table(Table::new());
        }
        let Value::Table(next) = entry else {
            unreachable!("made a table above")
        };
        at = next;
    }
    at.insert(last.to_string(), value);
}

/// Reads `path` and every base it `extends`, merging bases under derived files.
pub(crate) fn read_chain(path: &Path) -> Result<Merged, SpecError> {
    read_chain_from(path.to_path_buf(), None)
}

/// Like [`read_chain`], with the first file's text already in hand (`first`), e.g. for specs
/// that do not come from disk.
pub(crate) fn read_chain_from(
    path: PathBuf,
    mut first: Option<SourceFile>,
) -> Result<Merged, SpecError> {
    let mut files: Vec<SourceFile> = Vec::new();
    let mut canon_chain: Vec<PathBuf> = Vec::new();
    let mut tables: Vec<Table> = Vec::new();
    let mut next = Some(path);
    while let Some(p) = next.take() {
        let canon = std::fs::canonicalize(&p).unwrap_or_else(|_| p.clone());
        if let Some(first) = canon_chain.iter().position(|c| *c == canon) {
            let mut cycle: Vec<String> = canon_chain[first..]
                .iter()
                .map(|c| c.display().to_string())
                .collect();
            cycle.push(canon.display().to_string());
            let from = files.last().map_or(p.clone(), |f| f.path.clone());
            return Err(located_in(
                files.last(),
                &from,
                "extends",
                format!("`extends` forms a cycle: {}", cycle.join(" → ")),
            ));
        }
        if files.len() >= MAX_EXTENDS_DEPTH {
            return Err(SpecError::file(
                &p,
                format!("`extends` chain is deeper than {MAX_EXTENDS_DEPTH} files"),
            ));
        }
        let read = match first.take() {
            Some(f) => Ok(f),
            None => SourceFile::read(&p),
        };
        let file = read.map_err(|e| match files.last() {
            // A missing base is reported at the `extends` key that names it.
            Some(parent) => located_in(Some(parent), &parent.path, "extends", e.to_string()),
            None => e,
        })?;
        let mut table = file.parse()?;
        match table.remove("extends") {
            None => {}
            Some(Value::String(base)) => {
                let dir = p.parent().unwrap_or(Path::new("."));
                next = Some(dir.join(base));
            }
            Some(other) => {
                return Err(located_in(
                    Some(&file),
                    &file.path,
                    "extends",
                    format!(
                        "expected a path string to a base spec, found {}",
                        other.type_str()
                    ),
                ));
            }
        }
        canon_chain.push(canon);
        files.push(file);
        tables.push(table);
    }
    // Fold from the root base down to the file that was asked for.
    let mut merged = Table::new();
    while let Some(t) = tables.pop() {
        merge(&mut merged, t);
    }
    Ok(Merged {
        table: merged,
        files,
        overrides: 0,
    })
}

/// Deep-merges `over` into `base`: tables merge key by key, everything else (arrays included)
/// replaces.
pub(crate) fn merge(base: &mut Table, over: Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(Value::Table(b)), Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn located_in(file: Option<&SourceFile>, path: &Path, key: &str, message: String) -> SpecError {
    let segs = super::source::parse_path(key);
    let pos = file.and_then(|f| f.locate(&segs));
    SpecError {
        file: path.to_path_buf(),
        key: Some(key.to_string()),
        line: pos.map(|p| p.0),
        column: pos.map(|p| p.1),
        message,
    }
}

/// Builds an error about key path `key`, located in the most derived file that sets it.
pub(crate) fn locate_error(files: &[SourceFile], key: &[KeySegment], message: String) -> SpecError {
    // Prefer the file that sets the full path; else the first that sets the longest prefix.
    let mut best: Option<(&SourceFile, (usize, usize), usize)> = None;
    for f in files {
        for depth in (1..=key.len()).rev() {
            if let Some(pos) = f.locate_exact(&key[..depth]) {
                if best.is_none_or(|b| depth > b.2) {
                    best = Some((f, pos, depth));
                }
                break;
            }
        }
        if best.is_some_and(|b| b.2 == key.len()) {
            break;
        }
    }
    let fallback = files.first();
    // An override is one line: its name says all a line and column would.
    let best = best.map(|(f, pos, depth)| {
        let in_override = f
            .path
            .to_str()
            .is_some_and(|p| p.starts_with(OVERRIDE_PREFIX));
        (f, (!in_override).then_some(pos), depth)
    });
    SpecError {
        file: best
            .map(|b| b.0.path.clone())
            .or_else(|| fallback.map(|f| f.path.clone()))
            .unwrap_or_default(),
        key: (!key.is_empty()).then(|| format_path(key)),
        line: best.and_then(|b| b.1).map(|p| p.0),
        column: best.and_then(|b| b.1).map(|p| p.1),
        message,
    }
}

/// Deserializes the merged table into the typed spec, with the key path of the first type error.
/// Top-level sections the framework does not define are set aside first (they belong to the
/// environment, which reads them with [`TaskSpec::section`]).
pub(crate) fn deserialize(merged: Merged) -> Result<(TaskSpec, Vec<SourceFile>), SpecErrors> {
    let Merged {
        mut table, files, ..
    } = merged;
    let foreign: Vec<String> = table
        .keys()
        .filter(|k| !TaskSpec::SECTIONS.contains(&k.as_str()))
        .cloned()
        .collect();
    let mut sections = Table::new();
    for k in foreign {
        if let Some(v) = table.remove(&k) {
            sections.insert(k, v);
        }
    }
    match deserialize_at::<TaskSpec>(Value::Table(table), &[], &files) {
        Ok(mut spec) => {
            spec.sections = sections;
            Ok((spec, files))
        }
        Err(e) => Err(e.into()),
    }
}

/// Deserializes `value`, found at key path `prefix` of the spec, into `T`; a type error is
/// located at its full key path in the file that set it.
pub(crate) fn deserialize_at<T: serde::de::DeserializeOwned>(
    value: Value,
    prefix: &[KeySegment],
    files: &[SourceFile],
) -> Result<T, SpecError> {
    let result: Result<T, serde_path_to_error::Error<toml::de::Error>> =
        serde_path_to_error::deserialize(value);
    result.map_err(|err| {
        let mut path: Vec<KeySegment> = prefix.to_vec();
        path.extend(err.path().iter().filter_map(|s| match s {
            serde_path_to_error::Segment::Map { key } => Some(KeySegment::Key(key.clone())),
            serde_path_to_error::Segment::Seq { index } => Some(KeySegment::Index(*index)),
            serde_path_to_error::Segment::Enum { variant } => {
                Some(KeySegment::Key(variant.clone()))
            }
            serde_path_to_error::Segment::Unknown => None,
        }));
        let message = err.inner().message().trim().to_string();
        // serde reports unknown and missing keys at their parent; point at the key itself.
        if let Some(name) = backticked(&message, "unknown field `")
            && path.last() != Some(&KeySegment::Key(name.clone()))
        {
            path.push(KeySegment::Key(name));
        } else if let Some(name) = backticked(&message, "unknown variant `") {
            // A variant is a key only in table form (`{ liftd = {…} }`), not as a string value.
            let mut with = path.clone();
            with.push(KeySegment::Key(name));
            if files.iter().any(|f| f.locate_exact(&with).is_some()) {
                path = with;
            }
        }
        let message = if message.starts_with("missing field") && path.is_empty() {
            format!("{message} (a required section)")
        } else {
            message
        };
        locate_error(files, &path, message)
    })
}

fn backticked(message: &str, prefix: &str) -> Option<String> {
    let rest = message.strip_prefix(prefix)?;
    rest.split('`').next().map(str::to_string)
}

impl SourceFile {
    /// Like [`SourceFile::locate`] but only when the file sets the whole path.
    pub(crate) fn locate_exact(&self, path: &[KeySegment]) -> Option<(usize, usize)> {
        // A cheap check that every key of the path appears in the text keeps this from parsing
        // files that cannot contain the path.
        let keys_present = path.iter().all(|s| match s {
            KeySegment::Key(k) => self.text.contains(k.as_str()),
            KeySegment::Index(_) => true,
        });
        if !keys_present {
            return None;
        }
        let table = toml::de::DeTable::parse(&self.text).ok()?;
        if !sets_path(table.get_ref(), path) {
            return None;
        }
        self.locate(path)
    }
}

fn sets_path(table: &toml::de::DeTable, path: &[KeySegment]) -> bool {
    use toml::de::DeValue;
    let Some((KeySegment::Key(first), rest)) = path.split_first() else {
        return path.is_empty();
    };
    let Some((_, v)) = table.iter().find(|(k, _)| k.get_ref() == first) else {
        return false;
    };
    let mut value = v.get_ref();
    let mut rest = rest;
    loop {
        match (rest.split_first(), value) {
            (None, _) => return true,
            (Some((KeySegment::Index(i), r)), DeValue::Array(items)) => match items.get(*i) {
                Some(item) => {
                    value = item.get_ref();
                    rest = r;
                }
                None => return false,
            },
            (Some((KeySegment::Key(_), _)), DeValue::Table(t)) => return sets_path(t, rest),
            _ => return false,
        }
    }
}
