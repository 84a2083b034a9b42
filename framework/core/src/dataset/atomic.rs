//! Write-to-temporary-then-rename, so readers and killed runs never see half a file.

use std::fs::File;
use std::io::Write;
use std::path::Path;

use super::DatasetError;

/// Writes `bytes` to `path` atomically: to a temporary file in the same folder (so the rename
/// stays on one file system), flushed to disk, then renamed over `path`.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), DatasetError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .ok_or_else(|| DatasetError::io(path, "not a file path"))?
        .to_string_lossy();
    // The process id keeps two writers of one folder from sharing a temporary name.
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = File::create(&tmp).map_err(|e| DatasetError::io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| DatasetError::io(&tmp, e))?;
        f.sync_all().map_err(|e| DatasetError::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| DatasetError::io(path, e))
    })();
    if result.is_err() {
        // Best effort: a failed write must not leave its temporary behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}
