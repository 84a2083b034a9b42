//! Getting `model.safetensors` of a Hugging Face hub repository (`facebook/dinov2-small`, …)
//! with the `hf-hub` crate (blocking, over ureq). The endpoint is `$HF_ENDPOINT` or
//! huggingface.co; the token sent is `$HF_TOKEN`, else the one `huggingface-cli login` stored
//! in `$HF_HOME/token`, as `huggingface_hub` does (hf-hub itself reads only the file). hf-hub's
//! own cache is pointed at the fetch's temporary folder: the file enters the SKIL cache only
//! after it loads as the model it should be.

use std::path::Path;

use hf_hub::api::sync::ApiBuilder;

use super::{WeightsError, io};

/// The file a DINOv2 repository on the hub holds its weights in.
pub const HUB_FILE: &str = "model.safetensors";

/// The hub's address when `$HF_ENDPOINT` names none.
pub const DEFAULT_ENDPOINT: &str = "https://huggingface.co";

/// Downloads `repo`'s [`HUB_FILE`] from `endpoint` into `dir` and returns its bytes.
pub(crate) fn download(repo: &str, endpoint: &str, dir: &Path) -> Result<Vec<u8>, WeightsError> {
    let fail = |message: String| WeightsError::Hub {
        repo: repo.to_string(),
        endpoint: endpoint.to_string(),
        message,
    };
    let mut builder = ApiBuilder::from_env()
        .with_endpoint(endpoint.to_string())
        .with_cache_dir(dir.to_path_buf())
        .with_progress(false);
    if let Some(token) = std::env::var("HF_TOKEN").ok().filter(|t| !t.is_empty()) {
        builder = builder.with_token(Some(token));
    }
    let api = builder.build().map_err(|e| fail(e.to_string()))?;
    let path = api
        .model(repo.to_string())
        .download(HUB_FILE)
        .map_err(|e| fail(e.to_string()))?;
    std::fs::read(&path).map_err(io(&path))
}
