//! The plugin side: the safe traits a plugin implements, the views of host data its methods
//! receive, the owned results they return, and the parameter reader.
//!
//! Nothing here needs the host: a plugin can unit-test its implementation by building the views
//! with their `new` constructors and [`Params::from_entries`].

use std::collections::BTreeSet;
use std::fmt;

use crate::types::{
    AbiFeatureShape, AbiFeatureView, AbiImage, AbiMask, AbiObsWindow, AbiParamDoc, AbiParamKind,
    AbiParams, AbiPixel, AbiPolicyInfo,
};

/// A pixel position (column `u`, row `v`), as proposers return them.
pub type Pixel = AbiPixel;

/// Horizons and dimensions of a policy (see [`Policy::info`]).
pub type PolicyInfo = AbiPolicyInfo;

/// What kind of failure an [`Error`] is; decides the [`AbiStatus`](crate::AbiStatus) the host sees.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrorKind {
    /// The plugin could not do what was asked.
    Failed,
    /// Parameter `key` is invalid; the host reports it as `<section>.params.<key>`.
    Param {
        /// The key inside the plugin's `params` table.
        key: String,
    },
    /// The input data was malformed.
    InvalidInput,
}

/// An error returned by a plugin method. `From<String>` and `From<&str>` make
/// [`ErrorKind::Failed`] errors, so `Result<_, String>` code converts with `?`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Error {
    kind: ErrorKind,
    message: String,
}

impl Error {
    /// A failure with `message`.
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Failed,
            message: message.into(),
        }
    }

    /// An invalid parameter `key` (without the section prefix) with what was expected.
    pub fn param(key: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::Param { key: key.into() },
            message: message.into(),
        }
    }

    /// Malformed input data.
    pub fn invalid_input(message: impl Into<String>) -> Self {
        Self {
            kind: ErrorKind::InvalidInput,
            message: message.into(),
        }
    }

    /// The kind of failure.
    pub fn kind(&self) -> &ErrorKind {
        &self.kind
    }

    /// The message, without the key of a parameter error.
    pub fn message(&self) -> &str {
        &self.message
    }

    pub(crate) fn into_parts(self) -> (ErrorKind, String) {
        (self.kind, self.message)
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            ErrorKind::Param { key } => write!(f, "`{key}`: {}", self.message),
            _ => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for Error {}

impl From<String> for Error {
    fn from(message: String) -> Self {
        Self::new(message)
    }
}

impl From<&str> for Error {
    fn from(message: &str) -> Self {
        Self::new(message)
    }
}

/// Builds a slice from a pointer and length lent by the host, refusing null or misaligned
/// pointers instead of trusting them.
///
/// # Safety
/// If `ptr` is non-null and aligned it must point at `len` initialised values valid for `'a`.
pub(crate) unsafe fn lent_slice<'a, T>(
    ptr: *const T,
    len: usize,
    what: &str,
) -> Result<&'a [T], Error> {
    if len == 0 {
        return Ok(&[]);
    }
    if ptr.is_null() {
        return Err(Error::invalid_input(format!(
            "{what}: null pointer with length {len}"
        )));
    }
    if !ptr.is_aligned() {
        return Err(Error::invalid_input(format!("{what}: misaligned pointer")));
    }
    // SAFETY: non-null and aligned, checked above; `len` valid values by the caller's contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, len) })
}

/// Dereferences a struct pointer lent by the host.
///
/// # Safety
/// If non-null and aligned, `ptr` must point at a valid `T` for `'a`.
pub(crate) unsafe fn lent_ref<'a, T>(ptr: *const T, what: &str) -> Result<&'a T, Error> {
    if ptr.is_null() || !ptr.is_aligned() {
        return Err(Error::invalid_input(format!(
            "{what}: null or misaligned pointer"
        )));
    }
    // SAFETY: non-null and aligned, checked above; valid by the caller's contract.
    Ok(unsafe { &*ptr })
}

/// A parameter value, as the host passes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue<'a> {
    /// `true` or `false`.
    Bool(bool),
    /// An integer.
    Integer(i64),
    /// A float.
    Float(f64),
    /// A string.
    String(&'a str),
    /// An array, table or date, as TOML text (e.g. `[1, 2, 3]`).
    Other(&'a str),
}

impl ParamValue<'_> {
    /// The TOML type name, for error messages.
    pub fn type_str(&self) -> &'static str {
        match self {
            Self::Bool(_) => "boolean",
            Self::Integer(_) => "integer",
            Self::Float(_) => "float",
            Self::String(_) => "string",
            Self::Other(_) => "array, table or date",
        }
    }
}

/// A plugin's parameters: the top-level keys of its `params` table as typed values, plus the
/// whole table as TOML text ([`Params::toml`]) for plugins that bring their own TOML parser.
///
/// Like skil-core's `ParamReader`, every getter records its key and [`Params::finish`] fails on
/// keys nobody asked for, so a typo in a spec is an error rather than a silent default.
#[derive(Debug, Clone)]
pub struct Params<'a> {
    entries: Vec<(&'a str, ParamValue<'a>)>,
    toml: &'a str,
    seen: BTreeSet<String>,
}

impl<'a> Params<'a> {
    /// Parameters from explicit entries and their TOML text (for tests of a plugin without a
    /// host; `toml` may be empty).
    pub fn from_entries(entries: Vec<(&'a str, ParamValue<'a>)>, toml: &'a str) -> Self {
        Self {
            entries,
            toml,
            seen: BTreeSet::new(),
        }
    }

    /// Reads the parameters the host lent for a `create` call.
    ///
    /// # Safety
    /// `params`, if non-null and aligned, must point at an [`AbiParams`] whose pointers are
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(params: *const AbiParams) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let p = unsafe { lent_ref(params, "params") }?;
        // SAFETY: `entries`/`len` describe the host's array, valid for the call.
        let raw = unsafe { lent_slice(p.entries, p.len, "params.entries") }?;
        let text = |s: &crate::AbiStr, what: &str| -> Result<&'a str, Error> {
            // SAFETY: the host lends its strings for the call.
            let bytes = unsafe { lent_slice(s.ptr, s.len, what) }?;
            std::str::from_utf8(bytes)
                .map_err(|e| Error::invalid_input(format!("{what}: not UTF-8: {e}")))
        };
        let mut entries = Vec::with_capacity(raw.len());
        for e in raw {
            let key = text(&e.key, "parameter key")?;
            let value = match e.kind {
                AbiParamKind::BOOL => ParamValue::Bool(e.boolean != 0),
                AbiParamKind::INTEGER => ParamValue::Integer(e.integer),
                AbiParamKind::FLOAT => ParamValue::Float(e.float),
                AbiParamKind::STRING => ParamValue::String(text(&e.text, key)?),
                AbiParamKind::OTHER => ParamValue::Other(text(&e.text, key)?),
                AbiParamKind(other) => {
                    return Err(Error::invalid_input(format!(
                        "parameter `{key}`: unknown type tag {other}"
                    )));
                }
            };
            entries.push((key, value));
        }
        Ok(Self::from_entries(entries, text(&p.toml, "params.toml")?))
    }

    /// The whole `params` table as a TOML document.
    pub fn toml(&self) -> &'a str {
        self.toml
    }

    /// Every entry, in the host's order (reading them this way marks nothing as used).
    pub fn entries(&self) -> impl Iterator<Item = (&'a str, ParamValue<'a>)> + '_ {
        self.entries.iter().copied()
    }

    /// Marks `key` as used and returns its value.
    pub fn get(&mut self, key: &str) -> Option<ParamValue<'a>> {
        self.seen.insert(key.to_string());
        self.entries
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, v)| *v)
    }

    fn wrong(key: &str, expected: &str, found: ParamValue<'_>) -> Error {
        Error::param(
            key,
            format!("expected {expected}, found {}", found.type_str()),
        )
    }

    /// A boolean with a default.
    pub fn bool(&mut self, key: &str, default: bool) -> Result<bool, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Bool(b)) => Ok(b),
            Some(v) => Err(Self::wrong(key, "true or false", v)),
        }
    }

    /// An integer with a default.
    pub fn i64(&mut self, key: &str, default: i64) -> Result<i64, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Integer(i)) => Ok(i),
            Some(v) => Err(Self::wrong(key, "an integer", v)),
        }
    }

    /// A non-negative integer with a default.
    pub fn u64(&mut self, key: &str, default: u64) -> Result<u64, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Integer(i)) => u64::try_from(i)
                .map_err(|_| Error::param(key, format!("expected an integer ≥ 0, found {i}"))),
            Some(v) => Err(Self::wrong(key, "an integer", v)),
        }
    }

    /// A non-negative integer that fits a `usize`, with a default.
    pub fn usize(&mut self, key: &str, default: usize) -> Result<usize, Error> {
        let v = self.u64(key, default as u64)?;
        usize::try_from(v).map_err(|_| Error::param(key, format!("{v} is too large")))
    }

    /// A number (integers are accepted) with a default.
    pub fn f64(&mut self, key: &str, default: f64) -> Result<f64, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::Float(x)) => Ok(x),
            Some(ParamValue::Integer(i)) => Ok(i as f64),
            Some(v) => Err(Self::wrong(key, "a number", v)),
        }
    }

    /// A string with a default.
    pub fn str(&mut self, key: &str, default: &'a str) -> Result<&'a str, Error> {
        match self.get(key) {
            None => Ok(default),
            Some(ParamValue::String(s)) => Ok(s),
            Some(v) => Err(Self::wrong(key, "a string", v)),
        }
    }

    /// Fails on the first key that no getter asked for, listing the known ones.
    pub fn finish(self) -> Result<(), Error> {
        match self.entries.iter().find(|(k, _)| !self.seen.contains(*k)) {
            None => Ok(()),
            Some((k, _)) => {
                let known: Vec<&str> = self.seen.iter().map(String::as_str).collect();
                Err(Error::param(
                    *k,
                    format!("unknown parameter (known: {})", known.join(", ")),
                ))
            }
        }
    }
}

/// An RGB image lent by the host: `height × width × 3` bytes, row-major.
#[derive(Debug, Clone, Copy)]
pub struct ImageRef<'a> {
    width: u32,
    height: u32,
    data: &'a [u8],
}

impl<'a> ImageRef<'a> {
    /// Wraps `data`, which must hold `width × height × 3` bytes with both sizes > 0.
    pub fn new(width: u32, height: u32, data: &'a [u8]) -> Result<Self, Error> {
        let expected = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(3));
        if width == 0 || height == 0 || expected != Some(data.len()) {
            return Err(Error::invalid_input(format!(
                "image: expected {height}×{width}×3 bytes with width, height > 0, got {}",
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// # Safety
    /// `image`, if non-null and aligned, must point at an [`AbiImage`] whose buffer is valid
    /// for `'a`.
    pub(crate) unsafe fn from_abi(image: *const AbiImage) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let i = unsafe { lent_ref(image, "image") }?;
        // SAFETY: the host lends `len` bytes at `data` for the call.
        let data = unsafe { lent_slice(i.data, i.len, "image.data") }?;
        Self::new(i.width, i.height, data)
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The flat row-major bytes.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }
    /// The `[r, g, b]` bytes at column `u`, row `v` (panics outside the image).
    pub fn rgb(&self, u: u32, v: u32) -> [u8; 3] {
        assert!(
            u < self.width && v < self.height,
            "pixel ({u}, {v}) outside the image"
        );
        let i = (v as usize * self.width as usize + u as usize) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
}

/// A binary mask lent by the host: `height × width` flags, row-major.
#[derive(Debug, Clone, Copy)]
pub struct MaskRef<'a> {
    width: u32,
    height: u32,
    data: &'a [u8],
}

impl<'a> MaskRef<'a> {
    /// Wraps `data` (`width × height` bytes, non-zero = selected, both sizes > 0).
    pub fn new(width: u32, height: u32, data: &'a [u8]) -> Result<Self, Error> {
        let expected = (width as usize).checked_mul(height as usize);
        if width == 0 || height == 0 || expected != Some(data.len()) {
            return Err(Error::invalid_input(format!(
                "mask: expected {height}×{width} bytes with width, height > 0, got {}",
                data.len()
            )));
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// # Safety
    /// `mask`, if non-null and aligned, must point at an [`AbiMask`] whose buffer is valid for
    /// `'a`.
    pub(crate) unsafe fn from_abi(mask: *const AbiMask) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let m = unsafe { lent_ref(mask, "mask") }?;
        // SAFETY: the host lends `len` bytes at `data` for the call.
        let data = unsafe { lent_slice(m.data, m.len, "mask.data") }?;
        Self::new(m.width, m.height, data)
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Whether pixel `(u, v)` is inside the mask's image and selected.
    pub fn get(&self, u: u32, v: u32) -> bool {
        u < self.width
            && v < self.height
            && self.data[v as usize * self.width as usize + u as usize] != 0
    }
    /// Number of selected pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b != 0).count()
    }
    /// The selected pixels in row-major order.
    pub fn pixels(&self) -> impl Iterator<Item = Pixel> + 'a {
        let w = self.width as usize;
        self.data
            .iter()
            .enumerate()
            .filter(|(_, b)| **b != 0)
            .map(move |(i, _)| Pixel::new((i % w) as u32, (i / w) as u32))
    }
}

fn check_shape(shape: &AbiFeatureShape, len: usize) -> Result<(), Error> {
    let s = shape;
    if s.grid_h == 0
        || s.grid_w == 0
        || s.dim == 0
        || s.image_width == 0
        || s.image_height == 0
        || s.values() != Some(len)
    {
        return Err(Error::invalid_input(format!(
            "feature map: expected {}×{}×{} values with every size > 0 over a non-empty image \
             ({}×{}), got {len}",
            s.grid_h, s.grid_w, s.dim, s.image_width, s.image_height
        )));
    }
    Ok(())
}

/// A feature map lent by the host (a proposer's input).
#[derive(Debug, Clone, Copy)]
pub struct FeaturesRef<'a> {
    shape: AbiFeatureShape,
    data: &'a [f32],
}

impl<'a> FeaturesRef<'a> {
    /// Wraps a row-major `grid_h × grid_w × dim` buffer of the given shape.
    pub fn new(shape: AbiFeatureShape, data: &'a [f32]) -> Result<Self, Error> {
        check_shape(&shape, data.len())?;
        Ok(Self { shape, data })
    }

    /// # Safety
    /// `view`, if non-null and aligned, must point at an [`AbiFeatureView`] whose buffer is
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(view: *const AbiFeatureView) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let f = unsafe { lent_ref(view, "features") }?;
        // SAFETY: the host lends `len` values at `data` for the call.
        let data = unsafe { lent_slice(f.data, f.len, "features.data") }?;
        Self::new(f.shape, data)
    }

    /// The shape.
    pub fn shape(&self) -> AbiFeatureShape {
        self.shape
    }
    /// Feature dimension D.
    pub fn dim(&self) -> usize {
        self.shape.dim
    }
    /// The flat row-major values.
    pub fn data(&self) -> &'a [f32] {
        self.data
    }
    /// The feature vector of grid cell `(row, col)` (panics outside the grid).
    pub fn cell(&self, row: usize, col: usize) -> &'a [f32] {
        assert!(
            row < self.shape.grid_h && col < self.shape.grid_w,
            "cell outside the grid"
        );
        let i = (row * self.shape.grid_w + col) * self.shape.dim;
        &self.data[i..i + self.shape.dim]
    }
    /// The feature vector of the grid cell that covers image pixel `(u, v)` (nearest cell,
    /// clamped at the edges).
    pub fn cell_at_pixel(&self, u: u32, v: u32) -> &'a [f32] {
        let s = &self.shape;
        let row = ((v as f64 + 0.5) * s.grid_h as f64 / s.image_height as f64) as usize;
        let col = ((u as f64 + 0.5) * s.grid_w as f64 / s.image_width as f64) as usize;
        self.cell(row.min(s.grid_h - 1), col.min(s.grid_w - 1))
    }
}

/// A feature map a feature extractor returns.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureBuf {
    shape: AbiFeatureShape,
    data: Vec<f32>,
}

impl FeatureBuf {
    /// A row-major `grid_h × grid_w × dim` buffer of patches of `patch_size` pixels describing
    /// an image of `image_size = (width, height)`.
    pub fn new(
        grid_h: usize,
        grid_w: usize,
        dim: usize,
        patch_size: u32,
        image_size: (u32, u32),
        data: Vec<f32>,
    ) -> Result<Self, Error> {
        let shape = AbiFeatureShape {
            grid_h,
            grid_w,
            dim,
            patch_size,
            image_width: image_size.0,
            image_height: image_size.1,
        };
        check_shape(&shape, data.len()).map_err(|e| Error::new(e.message))?;
        Ok(Self { shape, data })
    }
    /// The shape.
    pub fn shape(&self) -> AbiFeatureShape {
        self.shape
    }
    /// The flat row-major values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    /// A view of the map, e.g. to feed it to a proposer in a test.
    pub fn as_ref(&self) -> FeaturesRef<'_> {
        FeaturesRef {
            shape: self.shape,
            data: &self.data,
        }
    }
    pub(crate) fn into_parts(self) -> (AbiFeatureShape, Vec<f32>) {
        (self.shape, self.data)
    }
}

/// An observation window lent by the host, oldest frame first.
#[derive(Debug, Clone, Copy)]
pub struct ObsRef<'a> {
    frames: usize,
    state_dim: usize,
    keypoints: usize,
    state: &'a [f32],
    descriptors: &'a [f32],
    stamps: &'a [f64],
}

impl<'a> ObsRef<'a> {
    /// Wraps `frames` frames: `frames × state_dim` states, `frames × keypoints × (keypoints + 3)`
    /// descriptor values (`keypoints` = 0 when there are none) and `frames` stamps.
    pub fn new(
        frames: usize,
        state_dim: usize,
        keypoints: usize,
        state: &'a [f32],
        descriptors: &'a [f32],
        stamps: &'a [f64],
    ) -> Result<Self, Error> {
        let token = keypoints
            .checked_add(3)
            .and_then(|t| t.checked_mul(keypoints));
        let want_desc = token.and_then(|t| t.checked_mul(frames));
        if frames == 0
            || frames.checked_mul(state_dim) != Some(state.len())
            || want_desc != Some(descriptors.len())
            || stamps.len() != frames
        {
            return Err(Error::invalid_input(format!(
                "observation window: {frames} frames (≥ 1) need {frames}×{state_dim} state values \
                 (got {}), {frames}×{keypoints}×({keypoints}+3) descriptor values (got {}) and \
                 {frames} stamps (got {})",
                state.len(),
                descriptors.len(),
                stamps.len()
            )));
        }
        Ok(Self {
            frames,
            state_dim,
            keypoints,
            state,
            descriptors,
            stamps,
        })
    }

    /// # Safety
    /// `obs`, if non-null and aligned, must point at an [`AbiObsWindow`] whose buffers are
    /// valid for `'a`.
    pub(crate) unsafe fn from_abi(obs: *const AbiObsWindow) -> Result<Self, Error> {
        // SAFETY: forwarded contract.
        let o = unsafe { lent_ref(obs, "obs") }?;
        // SAFETY: the host lends `state_len` values at `state` for the call.
        let state = unsafe { lent_slice(o.state, o.state_len, "obs.state") }?;
        // SAFETY: the host lends `descriptors_len` values at `descriptors` for the call.
        let descriptors =
            unsafe { lent_slice(o.descriptors, o.descriptors_len, "obs.descriptors") }?;
        // SAFETY: the host lends `stamps_len` values at `stamps` for the call.
        let stamps = unsafe { lent_slice(o.stamps, o.stamps_len, "obs.stamps") }?;
        Self::new(
            o.frames,
            o.state_dim,
            o.keypoints,
            state,
            descriptors,
            stamps,
        )
    }

    /// Number of frames T (the observation horizon).
    pub fn frames(&self) -> usize {
        self.frames
    }
    /// Length of each robot state vector.
    pub fn state_dim(&self) -> usize {
        self.state_dim
    }
    /// Number of keypoints N (0 without descriptors).
    pub fn keypoints(&self) -> usize {
        self.keypoints
    }
    /// Robot state of frame `t` (panics for `t ≥ frames`).
    pub fn state(&self, t: usize) -> &'a [f32] {
        &self.state[t * self.state_dim..(t + 1) * self.state_dim]
    }
    /// Descriptors of frame `t`: `N × (N + 3)` values, rows `[s_i, x, y, z]`.
    pub fn descriptors(&self, t: usize) -> &'a [f32] {
        let n = self.keypoints * (self.keypoints + 3);
        &self.descriptors[t * n..(t + 1) * n]
    }
    /// Time stamp of frame `t` in seconds since the episode start.
    pub fn stamp(&self, t: usize) -> f64 {
        self.stamps[t]
    }
}

/// A chunk of actions a policy returns: `steps × dim`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionChunkBuf {
    dim: usize,
    data: Vec<f32>,
}

impl ActionChunkBuf {
    /// Wraps a non-empty row-major buffer whose length is a multiple of `dim` (> 0).
    pub fn new(dim: usize, data: Vec<f32>) -> Result<Self, Error> {
        if dim == 0 || data.is_empty() || !data.len().is_multiple_of(dim) {
            return Err(Error::new(format!(
                "action chunk: expected a non-empty multiple of the action dimension {dim}, \
                 got {} values",
                data.len()
            )));
        }
        Ok(Self { dim, data })
    }
    /// Action dimension.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// The flat row-major values.
    pub fn data(&self) -> &[f32] {
        &self.data
    }
    pub(crate) fn into_parts(self) -> (usize, Vec<f32>) {
        (self.dim, self.data)
    }
}

/// Identifies the features a backbone produces (model name and weights fingerprint).
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct BackboneId {
    /// Model name.
    pub model: String,
    /// Fingerprint of the weights (e.g. hex sha256), or a fixed string for analytic features.
    pub weights: String,
}

/// A feature extractor, implemented safely by a plugin and exported with
/// [`export_plugin!`](crate::export_plugin). The host-side trait of the same name in skil-core
/// wraps it.
pub trait FeatureExtractor: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// Builds an instance from its parameters (call [`Params::finish`] to reject unknown keys).
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// Which model and weights produce the features.
    fn backbone_id(&self) -> BackboneId;
    /// Feature dimension D of the maps [`FeatureExtractor::extract`] returns.
    fn feature_dim(&self) -> usize;
    /// The patch-grid feature map of `image`.
    fn extract(&mut self, image: ImageRef<'_>) -> Result<FeatureBuf, Error>;
}

/// A keypoint proposer, implemented safely by a plugin.
pub trait KeypointProposer: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// Builds an instance from its parameters.
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// `count` pixels inside `mask`, chosen from the reference image's `features`; `seed` makes
    /// stochastic proposers reproducible.
    fn propose(
        &mut self,
        features: FeaturesRef<'_>,
        mask: MaskRef<'_>,
        count: usize,
        seed: u64,
    ) -> Result<Vec<Pixel>, Error>;
}

/// A policy, implemented safely by a plugin.
pub trait Policy: Sized + Send + 'static {
    /// Name shown by `skil plugins`.
    const NAME: &'static str;
    /// One line on what it does.
    const DESCRIPTION: &'static str;
    /// Its parameters.
    const PARAMS: &'static [AbiParamDoc];
    /// Builds an instance from its parameters.
    fn create(params: Params<'_>) -> Result<Self, Error>;
    /// Horizons and dimensions.
    fn info(&self) -> PolicyInfo;
    /// Clears per-episode state.
    fn reset(&mut self) -> Result<(), Error>;
    /// The actions to execute next, `action_horizon × action_dim`, oldest first.
    fn act(&mut self, obs: ObsRef<'_>) -> Result<ActionChunkBuf, Error>;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn params_read_typed_values_and_reject_unknown_keys() {
        let mut p = Params::from_entries(
            vec![
                ("n", ParamValue::Integer(3)),
                ("scale", ParamValue::Integer(2)),
                ("name", ParamValue::String("x")),
                ("typo", ParamValue::Bool(true)),
            ],
            "",
        );
        assert_eq!(p.usize("n", 1).unwrap(), 3);
        assert_eq!(p.f64("scale", 0.5).unwrap(), 2.0);
        assert_eq!(p.str("name", "y").unwrap(), "x");
        assert!(!p.bool("absent", false).unwrap());
        let err = p.finish().unwrap_err();
        assert_eq!(err.kind(), &ErrorKind::Param { key: "typo".into() });
        assert_eq!(
            err.to_string(),
            "`typo`: unknown parameter (known: absent, n, name, scale)"
        );
    }

    #[test]
    fn params_wrong_type_and_negative_are_param_errors() {
        let mut p = Params::from_entries(vec![("n", ParamValue::Integer(-1))], "");
        assert_eq!(
            p.u64("n", 0).unwrap_err().to_string(),
            "`n`: expected an integer ≥ 0, found -1"
        );
        let mut p = Params::from_entries(vec![("n", ParamValue::Other("[1]"))], "");
        assert_eq!(
            p.i64("n", 0).unwrap_err().to_string(),
            "`n`: expected an integer, found array, table or date"
        );
    }

    #[test]
    fn views_check_their_lengths() {
        assert!(ImageRef::new(2, 2, &[0; 11]).is_err());
        assert!(ImageRef::new(0, 0, &[]).is_err());
        let img = ImageRef::new(2, 1, &[1, 2, 3, 4, 5, 6]).unwrap();
        assert_eq!(img.rgb(1, 0), [4, 5, 6]);
        let mask = MaskRef::new(2, 2, &[0, 1, 7, 0]).unwrap();
        assert_eq!(
            mask.pixels().collect::<Vec<_>>(),
            vec![Pixel::new(1, 0), Pixel::new(0, 1)]
        );
        assert!(mask.get(0, 1) && !mask.get(0, 0) && !mask.get(9, 9));
        assert!(ObsRef::new(2, 1, 0, &[0.0; 2], &[], &[0.0; 2]).is_ok());
        assert!(ObsRef::new(2, 1, 1, &[0.0; 2], &[0.0; 4], &[0.0; 2]).is_err());
    }

    #[test]
    fn feature_cell_at_pixel_picks_the_covering_cell() {
        let shape = AbiFeatureShape {
            grid_h: 2,
            grid_w: 2,
            dim: 1,
            patch_size: 2,
            image_width: 4,
            image_height: 4,
        };
        let f = FeaturesRef::new(shape, &[0.0, 1.0, 2.0, 3.0]).unwrap();
        assert_eq!(f.cell_at_pixel(0, 0), &[0.0]);
        assert_eq!(f.cell_at_pixel(3, 0), &[1.0]);
        assert_eq!(f.cell_at_pixel(1, 2), &[2.0]);
        assert_eq!(f.cell_at_pixel(3, 3), &[3.0]);
        assert!(FeaturesRef::new(shape, &[0.0; 3]).is_err());
    }
}
