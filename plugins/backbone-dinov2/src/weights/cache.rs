//! The cache's contents: each `<name>.safetensors` with the sha256 recorded beside it, and
//! whether the file still hashes to it.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use super::{WeightsError, WeightsSource, cache_folder, io, source};
use crate::load::checksum_path;

/// What hashing a cached file found, against the sha256 recorded beside it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Integrity {
    /// Not hashed yet ([`list`] does not hash; [`CachedWeights::verify`] does).
    Unverified,
    /// No `.sha256` beside the file: nothing to check it against, and loads do not check it.
    NotRecorded,
    /// The file's sha256 is the recorded one.
    Ok,
    /// The file's sha256 differs from the recorded one: it is corrupt or was replaced, and loads
    /// refuse it.
    Mismatch {
        /// The sha256 of the file as it is now.
        actual: String,
    },
}

/// One entry of the cache.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CachedWeights {
    /// Cache name (file stem), e.g. `dinov2-small`.
    pub name: String,
    /// The safetensors file.
    pub path: PathBuf,
    /// File size in bytes.
    pub bytes: u64,
    /// The sha256 recorded beside it, if any (loads check it).
    pub sha256: Option<String>,
    /// Whether the file still has the recorded hash.
    pub integrity: Integrity,
    /// Where `fetch` gets it, for known names.
    pub source: Option<&'static WeightsSource>,
}

impl CachedWeights {
    /// Hashes the file and records in [`Self::integrity`] whether it matches the recorded
    /// sha256 (about a second for 100 MB).
    pub fn verify(&mut self) -> Result<&Integrity, WeightsError> {
        self.integrity = match &self.sha256 {
            None => Integrity::NotRecorded,
            Some(recorded) => {
                let actual = sha256_file(&self.path)?;
                if actual == recorded.to_lowercase() {
                    Integrity::Ok
                } else {
                    Integrity::Mismatch { actual }
                }
            }
        };
        Ok(&self.integrity)
    }
}

impl fmt::Display for CachedWeights {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{:<16} {:>8.1} MiB  sha256 {}",
            self.name,
            self.bytes as f64 / (1024.0 * 1024.0),
            self.sha256.as_deref().unwrap_or("(not recorded)")
        )?;
        match &self.integrity {
            Integrity::Unverified => write!(f, "  unverified")?,
            Integrity::NotRecorded => write!(f, "  unverified (no .sha256 beside it)")?,
            Integrity::Ok => write!(f, "  ok")?,
            Integrity::Mismatch { actual } => write!(
                f,
                "  MISMATCH: the file hashes to {actual} (`skil weights fetch {}` replaces it)",
                self.name
            )?,
        }
        if let Some(s) = self.source {
            write!(f, "  model {}: {}", s.model, s.description)?;
        }
        Ok(())
    }
}

/// Hex sha256 of the file at `path`, read in blocks.
pub(crate) fn sha256_file(path: &Path) -> Result<String, WeightsError> {
    use sha2::{Digest, Sha256};
    let mut file = std::fs::File::open(path).map_err(io(path))?;
    let mut hasher = Sha256::new();
    let mut block = vec![0u8; 1 << 20];
    loop {
        let n = file.read(&mut block).map_err(io(path))?;
        if n == 0 {
            break;
        }
        hasher.update(&block[..n]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// The weights cached in `home`, by name, with their recorded hashes but not hashed
/// ([`CachedWeights::verify`] hashes one). A missing folder is an empty cache.
pub fn list(home: &Path) -> Result<Vec<CachedWeights>, WeightsError> {
    let entries = match std::fs::read_dir(home) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(error) => return Err(cache_folder(home, "read")(error)),
    };
    let mut out = Vec::new();
    for entry in entries {
        let path = entry.map_err(cache_folder(home, "read"))?.path();
        let Some(name) = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_suffix(".safetensors"))
            .filter(|n| !n.starts_with('.'))
            .map(str::to_owned)
        else {
            continue;
        };
        let bytes = std::fs::metadata(&path).map_err(io(&path))?.len();
        let sha256 = std::fs::read_to_string(checksum_path(&path))
            .ok()
            .and_then(|t| t.split_whitespace().next().map(str::to_owned));
        out.push(CachedWeights {
            source: source(&name),
            integrity: if sha256.is_some() {
                Integrity::Unverified
            } else {
                Integrity::NotRecorded
            },
            name,
            path,
            bytes,
            sha256,
        });
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::load::sha256_hex;
    use crate::weights::cache_path;
    use skil_dataset::write_atomic;

    #[test]
    fn list_shows_cached_files_with_their_recorded_hash() {
        let dir = tempfile::tempdir().unwrap();
        assert!(list(&dir.path().join("absent")).unwrap().is_empty());
        let path = cache_path("dinov2-small", dir.path());
        write_atomic(&path, b"abc").unwrap();
        write_atomic(
            &checksum_path(&path),
            format!("{}  x\n", sha256_hex(b"abc")).as_bytes(),
        )
        .unwrap();
        write_atomic(&cache_path("mine", dir.path()), b"abcd").unwrap();
        let l = list(dir.path()).unwrap();
        assert_eq!(l.len(), 2);
        assert_eq!(l[0].name, "dinov2-small");
        assert_eq!(l[0].sha256.as_deref(), Some(sha256_hex(b"abc").as_str()));
        assert_eq!(l[0].source.map(|s| s.model), Some("vits14"));
        assert_eq!(
            (l[1].name.as_str(), l[1].bytes, l[1].sha256.clone()),
            ("mine", 4, None)
        );
        assert!(l[0].to_string().contains("dinov2-small"));
    }

    #[test]
    fn verify_hashes_the_file_against_its_recorded_sha256() {
        let dir = tempfile::tempdir().unwrap();
        let path = cache_path("dinov2-small", dir.path());
        std::fs::write(&path, b"weights").unwrap();
        std::fs::write(
            checksum_path(&path),
            format!("{}  dinov2-small.safetensors\n", sha256_hex(b"weights")),
        )
        .unwrap();
        std::fs::write(cache_path("mine", dir.path()), b"abcd").unwrap();

        let mut l = list(dir.path()).unwrap();
        assert_eq!(l[0].integrity, Integrity::Unverified);
        assert!(l[0].to_string().contains("unverified"), "{}", l[0]);
        assert_eq!(l[0].verify().unwrap(), &Integrity::Ok);
        assert!(l[0].to_string().contains("  ok"), "{}", l[0]);
        assert_eq!(l[1].verify().unwrap(), &Integrity::NotRecorded);
        assert!(l[1].to_string().contains("no .sha256"), "{}", l[1]);

        // Same size, one byte changed: only hashing tells.
        std::fs::write(&path, b"weightS").unwrap();
        let mut l = list(dir.path()).unwrap();
        let actual = sha256_hex(b"weightS");
        assert_eq!(
            l[0].verify().unwrap(),
            &Integrity::Mismatch {
                actual: actual.clone()
            }
        );
        let line = l[0].to_string();
        assert!(
            line.contains("MISMATCH")
                && line.contains(&actual)
                && line.contains(&sha256_hex(b"weights")),
            "{line}"
        );
    }
}
