//! The content-addressed part of the cache: every distinct weights file is kept once, named by
//! its sha256 (`blobs/sha256/<hex>.safetensors`), and a cache name (`<name>.safetensors`, with
//! `<name>.safetensors.sha256` saying which blob it is) is that blob under another name — a hard
//! link, or a copy on a file system without them. So two sources of one name (the hub's file and
//! PyPI's converted one) are two blobs, a spec can pin the exact bytes with
//! `weights = "sha256:<hex>"`, and a cache hit is decided by the content, not by the name.

use std::path::{Path, PathBuf};

use super::cache::sha256_file;
use super::{WeightsError, io};

/// The folder of the blobs under the cache `home`.
pub fn blob_folder(home: &Path) -> PathBuf {
    home.join("blobs").join("sha256")
}

/// Where the blob of sha256 `hex` sits under the cache `home`.
pub fn blob_path(home: &Path, hex: &str) -> PathBuf {
    blob_folder(home).join(format!("{}.safetensors", hex.to_lowercase()))
}

/// Whether `hex` is a sha256 written as 64 hexadecimal digits.
pub fn is_sha256(hex: &str) -> bool {
    hex.len() == 64 && hex.bytes().all(|b| b.is_ascii_hexdigit())
}

/// Whether the file at `path` exists and hashes to `hex`.
pub(crate) fn holds(path: &Path, hex: &str) -> Result<bool, WeightsError> {
    if !path.is_file() {
        return Ok(false);
    }
    Ok(sha256_file(path)? == hex.to_lowercase())
}

/// Stores `bytes` (whose sha256 is `hex`) as a blob of `home`, unless it is there already;
/// returns its path.
pub(crate) fn store(home: &Path, bytes: &[u8], hex: &str) -> Result<PathBuf, WeightsError> {
    let blob = blob_path(home, hex);
    if !holds(&blob, hex)? {
        let folder = blob_folder(home);
        std::fs::create_dir_all(&folder).map_err(io(&folder))?;
        skil_dataset::write_atomic(&blob, bytes).map_err(super::dataset_io(&blob))?;
    }
    Ok(blob)
}

/// Makes `name` (a cache entry) the blob `blob`: a hard link made beside `name` and renamed over
/// it, so a reader sees the old file or the new one; a copy where hard links fail.
pub(crate) fn link(blob: &Path, name: &Path) -> Result<(), WeightsError> {
    if same_file(blob, name) {
        return Ok(());
    }
    let file = name
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let staged = name.with_file_name(format!(".{file}.tmp-{}", std::process::id()));
    let _ = std::fs::remove_file(&staged);
    match std::fs::hard_link(blob, &staged) {
        Ok(()) => std::fs::rename(&staged, name).map_err(|e| {
            let _ = std::fs::remove_file(&staged);
            io(name)(e)
        }),
        Err(_) => {
            let bytes = std::fs::read(blob).map_err(io(blob))?;
            skil_dataset::write_atomic(name, &bytes).map_err(super::dataset_io(name))
        }
    }
}

/// Adopts a cache entry written before the blobs existed (`name`, which hashes to `hex`): it
/// becomes the blob, and `name` a link to it.
pub(crate) fn adopt(home: &Path, name: &Path, hex: &str) -> Result<PathBuf, WeightsError> {
    let blob = blob_path(home, hex);
    if !holds(&blob, hex)? {
        let folder = blob_folder(home);
        std::fs::create_dir_all(&folder).map_err(io(&folder))?;
        link(name, &blob)?;
    }
    link(&blob, name)?;
    Ok(blob)
}

/// Whether `a` and `b` are one file (the same inode; on other systems: never, so a link is
/// simply made again).
fn same_file(a: &Path, b: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (std::fs::metadata(a), std::fs::metadata(b)) {
            (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (a, b);
        false
    }
}

/// One blob of the cache.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Blob {
    /// Its sha256 (the file name).
    pub sha256: String,
    /// Its size in bytes.
    pub bytes: u64,
}

/// The blobs of the cache `home`, by hash (not hashed again: [`holds`] checks one).
pub fn blobs(home: &Path) -> Result<Vec<Blob>, WeightsError> {
    let folder = blob_folder(home);
    let entries = match std::fs::read_dir(&folder) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(&folder)(e)),
    };
    let mut out = Vec::new();
    for entry in entries {
        let path = entry.map_err(io(&folder))?.path();
        let Some(hex) = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix(".safetensors"))
            .filter(|h| is_sha256(h))
        else {
            continue;
        };
        let bytes = std::fs::metadata(&path).map_err(io(&path))?.len();
        out.push(Blob {
            sha256: hex.to_string(),
            bytes,
        });
    }
    out.sort_by(|a, b| a.sha256.cmp(&b.sha256));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::sha256_hex;

    #[test]
    fn a_stored_blob_is_named_by_its_hash_and_a_name_links_to_it() {
        let dir = tempfile::tempdir().unwrap();
        let home = dir.path();
        let hex = sha256_hex(b"weights");
        let blob = store(home, b"weights", &hex).unwrap();
        assert_eq!(blob, blob_path(home, &hex));
        assert_eq!(std::fs::read(&blob).unwrap(), b"weights");
        let name = home.join("dinov2-small.safetensors");
        link(&blob, &name).unwrap();
        assert_eq!(std::fs::read(&name).unwrap(), b"weights");
        #[cfg(unix)]
        assert!(same_file(&blob, &name), "a hard link, not a copy");
        // Storing again writes nothing new; relinking to another blob replaces the name.
        assert_eq!(store(home, b"weights", &hex).unwrap(), blob);
        let other = store(home, b"other", &sha256_hex(b"other")).unwrap();
        link(&other, &name).unwrap();
        assert_eq!(std::fs::read(&name).unwrap(), b"other");
        assert_eq!(
            std::fs::read(&blob).unwrap(),
            b"weights",
            "the old blob stays"
        );
        let listed = blobs(home).unwrap();
        assert_eq!(listed.len(), 2);
        assert!(listed.iter().all(|b| is_sha256(&b.sha256)));
        let left: Vec<_> = std::fs::read_dir(home)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert!(!left.iter().any(|n| n.contains(".tmp-")), "{left:?}");
    }

    #[test]
    fn an_entry_from_before_the_blobs_is_adopted_in_place() {
        let dir = tempfile::tempdir().unwrap();
        let home = dir.path();
        let name = home.join("dinov2-small.safetensors");
        std::fs::write(&name, b"old layout").unwrap();
        let hex = sha256_hex(b"old layout");
        let blob = adopt(home, &name, &hex).unwrap();
        assert!(holds(&blob, &hex).unwrap() && holds(&name, &hex).unwrap());
        assert!(!holds(&name, &sha256_hex(b"something else")).unwrap());
        assert!(is_sha256(&hex) && !is_sha256("abc") && !is_sha256(&"g".repeat(64)));
    }
}
