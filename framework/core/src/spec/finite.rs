//! Every float of a spec is finite: TOML can write `nan`, `inf` and `-inf`, and no key of a task
//! spec (typed section or plugin `params`) means anything by them. The check runs on the merged
//! table of the `extends` chain, before it is deserialized, so it reaches every value whatever
//! type will read it, and names the exact element (`camera.look_at[1]`) in the file that sets it.

use toml::{Table, Value};

use super::SpecError;
use super::load::locate_error;
use super::source::{KeySegment, SourceFile};

/// One error per non-finite float of `table`, located in `files` (most derived first), sorted
/// by file and line.
pub(crate) fn non_finite(table: &Table, files: &[SourceFile]) -> Vec<SpecError> {
    let mut found = Vec::new();
    let mut path = Vec::new();
    walk_table(table, &mut path, &mut found);
    let mut errors: Vec<SpecError> = found
        .into_iter()
        .map(|(path, x)| locate_error(files, &path, format!("expected a finite number, found {x}")))
        .collect();
    let file_rank = |e: &SpecError| files.iter().position(|f| f.path == e.file);
    errors.sort_by_key(|e| (file_rank(e), e.line, e.column));
    errors
}

fn walk_table(table: &Table, path: &mut Vec<KeySegment>, found: &mut Vec<(Vec<KeySegment>, f64)>) {
    for (k, v) in table {
        path.push(KeySegment::Key(k.clone()));
        walk_value(v, path, found);
        path.pop();
    }
}

fn walk_value(value: &Value, path: &mut Vec<KeySegment>, found: &mut Vec<(Vec<KeySegment>, f64)>) {
    match value {
        Value::Float(x) if !x.is_finite() => found.push((path.clone(), *x)),
        Value::Table(t) => walk_table(t, path, found),
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                path.push(KeySegment::Index(i));
                walk_value(item, path, found);
                path.pop();
            }
        }
        _ => {}
    }
}
