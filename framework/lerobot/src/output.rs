//! Writing a dataset folder all at once: into a staging folder beside the output, renamed into
//! place only when complete, so that a failed export or import leaves nothing at the output.

use std::path::{Path, PathBuf};

use super::LerobotError;

/// A staging folder for `out`; removed on drop unless committed.
#[derive(Debug)]
pub struct Staging {
    staging: PathBuf,
    out: PathBuf,
    committed: bool,
}

impl Staging {
    /// Checks that `out` does not exist or is an empty folder, and creates the staging folder
    /// `.<name>.partial-<pid>` beside it.
    pub fn new(out: &Path) -> Result<Self, LerobotError> {
        if out.exists() {
            let mut entries = std::fs::read_dir(out).map_err(|e| LerobotError::io(out, e))?;
            if entries.next().is_some() {
                return Err(LerobotError::OutputExists {
                    path: out.to_path_buf(),
                });
            }
        }
        let name = out
            .file_name()
            .and_then(|n| n.to_str())
            .ok_or_else(|| LerobotError::io(out, "the output needs a folder name"))?;
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| LerobotError::io(&parent, e))?;
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| LerobotError::io(&staging, e))?;
        }
        std::fs::create_dir(&staging).map_err(|e| LerobotError::io(&staging, e))?;
        Ok(Self {
            staging,
            out: out.to_path_buf(),
            committed: false,
        })
    }

    /// Where to write.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Renames the staging folder to the output.
    pub fn commit(mut self) -> Result<(), LerobotError> {
        if self.out.exists() {
            // Checked empty in `new`; `remove_dir` refuses if something appeared since.
            std::fs::remove_dir(&self.out).map_err(|e| LerobotError::io(&self.out, e))?;
        }
        std::fs::rename(&self.staging, &self.out).map_err(|e| LerobotError::io(&self.out, e))?;
        self.committed = true;
        Ok(())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}
