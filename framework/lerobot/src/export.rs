//! `skil dataset export --format lerobot`: a SKIL dataset as a LeRobot v3 dataset.
//!
//! Every tensor travels as a feature (see [`keys`]): RGB frames as PNG image features inside the
//! parquet (lossless, and no video codec is needed), depth, segmentation and segment poses as
//! arrays, the camera's intrinsics and pose as per-frame vectors. Episodes without actions or
//! segmentation (human videos) hold NaN actions and zero segmentation, and say so in the episode
//! metadata's `skil/*` columns, which together with `info.json`'s `skil` record let
//! [`crate::import`] restore the SKIL dataset bit for bit.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::types::{Float32Type, Float64Type, UInt16Type};
use arrow_array::{
    ArrayRef, BooleanArray, Float32Array, Int64Array, ListArray, RecordBatch, StringArray,
    UInt64Array,
};
use arrow_buffer::OffsetBuffer;
use arrow_schema::{DataType, Field, Schema};
use image::ImageEncoder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde_json::{Value, json};
use skil_core::types::POSE_VALUES;
use skil_dataset::{Dataset, EpisodeData, EpisodeMeta};

use super::LerobotError;
use super::columns::{images, nested, vector};
use super::info::{
    CHUNKS_SIZE, CODEBASE_VERSION, DATA_FILES_SIZE_IN_MB, DATA_PATH, Feature, INFO_PATH, Info,
    STATS_PATH, SkilInfo, TASKS_PATH, VIDEO_FILES_SIZE_IN_MB, episodes_file, fill_template, keys,
};
use super::output::Staging;
use super::stats::{ImageStats, MomentStats, VectorStats};

/// Settings of an export.
#[derive(Debug, Clone)]
pub struct ExportOptions {
    /// Frame rate when `meta.json` has none (datasets written before it was recorded).
    pub fps: Option<f64>,
    /// A data file is closed, and the next begun, once it reaches this size.
    pub data_file_size_mb: usize,
}

impl Default for ExportOptions {
    fn default() -> Self {
        Self {
            fps: None,
            data_file_size_mb: DATA_FILES_SIZE_IN_MB,
        }
    }
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct ExportSummary {
    /// Episodes written.
    pub episodes: usize,
    /// Frames written.
    pub frames: usize,
    /// The data files, relative to the output folder.
    pub data_files: Vec<String>,
    /// The features of `info.json`.
    pub features: Vec<String>,
}

/// Which optional tensors the export carries, decided over all episodes.
struct Layout {
    width: usize,
    height: usize,
    state: usize,
    action: usize,
    segmentation: bool,
    segments: Option<usize>,
}

/// Writes `dataset` as a LeRobot v3 dataset in `out`, which must not exist or be empty. The
/// dataset is written beside `out` and renamed into place, so a failed export leaves nothing.
pub fn export(
    dataset: &Dataset,
    out: &Path,
    options: &ExportOptions,
) -> Result<ExportSummary, LerobotError> {
    let meta = dataset.meta();
    let meta_path = dataset.dir().join(skil_dataset::META_FILE);
    let fps = options.fps.or(meta.fps).ok_or_else(|| {
        LerobotError::schema(
            &meta_path,
            "fps",
            "the dataset records no frame rate (it predates `fps` in meta.json); give one",
        )
    })?;
    if !(fps.is_finite() && fps > 0.0) {
        return Err(LerobotError::schema(
            &meta_path,
            "fps",
            format!("{fps} is not a frame rate"),
        ));
    }
    let staging = Staging::new(out)?;
    let root = staging.path();
    let layout = Layout {
        width: meta.camera.width as usize,
        height: meta.camera.height as usize,
        state: meta.dims.state,
        action: meta.dims.action,
        segmentation: meta.episodes.iter().any(|e| e.has_segmentation),
        segments: segment_count(dataset)?,
    };
    let task = meta.task_text.clone().unwrap_or_else(|| meta.task.clone());

    let mut files = DataFiles::new(root, options.data_file_size_mb);
    let mut rows = EpisodeRows::default();
    let mut global = FeatureStats::new(&layout);
    let mut index = 0usize;
    for (i, entry) in meta.episodes.iter().enumerate() {
        let ep = dataset.load_episode(i)?;
        if ep
            .segment_count()
            .is_some_and(|k| layout.segments.is_none_or(|most| k > most))
        {
            return Err(LerobotError::schema(
                dataset.dir().join(&entry.file),
                "segment_pose",
                format!(
                    "poses of {:?} segments, more than the {:?} of the dataset's feature (a \
                     LeRobot feature has one shape; fewer are padded)",
                    ep.segment_count(),
                    layout.segments
                ),
            ));
        }
        let batch = frame_batch(&layout, dataset, &ep, i, index, fps)?;
        let at = files.write(&batch)?;
        let mut stats = FeatureStats::new(&layout);
        stats.add_episode(&ep);
        global.extend(&stats);
        rows.push(entry, &ep, index, at, &stats);
        index += ep.frames();
    }
    let data_files = files.finish()?;

    write_episodes(root, &rows, &task)?;
    write_tasks(root, &task)?;
    let features = features(&layout);
    let feature_names: Vec<String> = features.keys().cloned().collect();
    let info = Info {
        codebase_version: CODEBASE_VERSION.into(),
        robot_type: Some(meta.robot.clone()),
        total_episodes: meta.episodes.len(),
        total_frames: index,
        total_tasks: 1,
        chunks_size: CHUNKS_SIZE,
        data_files_size_in_mb: Some(options.data_file_size_mb),
        video_files_size_in_mb: Some(VIDEO_FILES_SIZE_IN_MB),
        fps,
        splits: BTreeMap::from([("train".into(), format!("0:{}", meta.episodes.len()))]),
        data_path: DATA_PATH.into(),
        video_path: None,
        features,
        skil: Some(SkilInfo {
            version: meta.version,
            spec_hash: meta.spec_hash.clone(),
            task: meta.task.clone(),
            robot: meta.robot.clone(),
            camera: meta.camera.clone(),
            dims: meta.dims,
            fps: meta.fps,
            task_text: meta.task_text.clone(),
        }),
    };
    let info_json =
        serde_json::to_value(&info).map_err(|e| LerobotError::io(root.join(INFO_PATH), e))?;
    write_json(root, INFO_PATH, &info_json)?;
    write_json(root, STATS_PATH, &global.to_json())?;
    staging.commit()?;
    Ok(ExportSummary {
        episodes: meta.episodes.len(),
        frames: index,
        data_files,
        features: feature_names,
    })
}

/// The segment count K of the dataset's segment poses: from `meta.json`'s features, or, in a
/// dataset that predates them, from the first episode that has poses.
fn segment_count(dataset: &Dataset) -> Result<Option<usize>, LerobotError> {
    if let Some(f) = dataset.meta().features.get("segment_pose") {
        return Ok(f.shape.first().copied());
    }
    if !dataset.meta().features.is_empty() {
        return Ok(None);
    }
    for i in 0..dataset.len() {
        if let Some(k) = dataset.load_episode(i)?.segment_count() {
            return Ok(Some(k));
        }
    }
    Ok(None)
}

/// The five per-frame index features LeRobot adds to every dataset.
const INDEX_KEYS: [&str; 4] = [
    keys::FRAME_INDEX,
    keys::EPISODE_INDEX,
    keys::INDEX,
    keys::TASK_INDEX,
];

/// `info.json`'s features for `layout`, LeRobot's index features included.
fn features(layout: &Layout) -> BTreeMap<String, Feature> {
    let (h, w) = (layout.height, layout.width);
    let mut f = BTreeMap::new();
    let hw = ["height", "width"];
    f.insert(
        keys::IMAGE.into(),
        Feature::new("image", &[h, w, 3], &["height", "width", "channels"]),
    );
    f.insert(keys::DEPTH.into(), Feature::new("float32", &[h, w], &hw));
    if layout.segmentation {
        f.insert(
            keys::SEGMENTATION.into(),
            Feature::new("uint16", &[h, w], &hw),
        );
    }
    if let Some(k) = layout.segments {
        f.insert(
            keys::SEGMENT_POSE.into(),
            Feature::new("float32", &[k, POSE_VALUES], &["segment", "pose"]),
        );
    }
    f.insert(
        keys::INTRINSICS.into(),
        Feature::new("float64", &[4], &["fx", "fy", "cx", "cy"]),
    );
    f.insert(
        keys::CAMERA_POSE.into(),
        Feature::new("float64", &[7], &["x", "y", "z", "qw", "qx", "qy", "qz"]),
    );
    f.insert(
        keys::STATE.into(),
        Feature::new("float32", &[layout.state], &[]),
    );
    f.insert(
        keys::ACTION.into(),
        Feature::new("float32", &[layout.action], &[]),
    );
    f.insert(keys::TIMESTAMP.into(), Feature::new("float32", &[1], &[]));
    for k in INDEX_KEYS {
        f.insert(k.into(), Feature::new("int64", &[1], &[]));
    }
    f
}

/// The `huggingface` schema metadata `datasets` reads its features from, so that a plain
/// `datasets.load_dataset("parquet", …)` decodes the images too.
fn hf_features(layout: &Layout) -> Value {
    let value = |dtype: &str| json!({"dtype": dtype, "_type": "Value"});
    let sequence =
        |dtype: &str, n: usize| json!({"feature": value(dtype), "length": n, "_type": "Sequence"});
    let array2 = |dtype: &str, shape: [usize; 2]| json!({"shape": shape, "dtype": dtype, "_type": "Array2D"});
    let (h, w) = (layout.height, layout.width);
    let mut f = serde_json::Map::new();
    f.insert(keys::IMAGE.into(), json!({"_type": "Image"}));
    f.insert(keys::DEPTH.into(), array2("float32", [h, w]));
    if layout.segmentation {
        f.insert(keys::SEGMENTATION.into(), array2("uint16", [h, w]));
    }
    if let Some(k) = layout.segments {
        f.insert(
            keys::SEGMENT_POSE.into(),
            array2("float32", [k, POSE_VALUES]),
        );
    }
    f.insert(keys::INTRINSICS.into(), sequence("float64", 4));
    f.insert(keys::CAMERA_POSE.into(), sequence("float64", 7));
    f.insert(keys::STATE.into(), sequence("float32", layout.state));
    f.insert(keys::ACTION.into(), sequence("float32", layout.action));
    f.insert(keys::TIMESTAMP.into(), value("float32"));
    for k in INDEX_KEYS {
        f.insert(k.into(), value("int64"));
    }
    json!({"info": {"features": f}})
}

/// A schema of `columns` (all nullable, as pyarrow writes them) with `huggingface` metadata.
fn batch(
    columns: Vec<(&str, ArrayRef)>,
    hf: Option<Value>,
    path: &Path,
) -> Result<RecordBatch, LerobotError> {
    let fields: Vec<Field> = columns
        .iter()
        .map(|(name, a)| Field::new(*name, a.data_type().clone(), true))
        .collect();
    let mut schema = Schema::new(fields);
    if let Some(hf) = hf {
        schema = schema.with_metadata(HashMap::from([("huggingface".into(), hf.to_string())]));
    }
    RecordBatch::try_new(
        Arc::new(schema),
        columns.into_iter().map(|(_, a)| a).collect(),
    )
    .map_err(|e| LerobotError::io(path, format!("arrow batch: {e}")))
}

/// The rows of episode `episode` (dataset frames `first..`) in the data files' schema.
fn frame_batch(
    layout: &Layout,
    dataset: &Dataset,
    ep: &EpisodeData,
    episode: usize,
    first: usize,
    fps: f64,
) -> Result<RecordBatch, LerobotError> {
    let t = ep.frames();
    let (h, w) = (layout.height, layout.width);
    let path = dataset.dir().join(skil_dataset::episode_file_name(episode));
    let mut pngs = Vec::with_capacity(t);
    let mut names = Vec::with_capacity(t);
    for (f, rgb) in ep.rgb().chunks_exact(3 * h * w).enumerate() {
        let mut png = Vec::new();
        image::codecs::png::PngEncoder::new(&mut png)
            .write_image(rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8)
            .map_err(|e| LerobotError::io(&path, format!("frame {f}: PNG encoding: {e}")))?;
        pngs.push(png);
        names.push(format!("episode-{episode:06}/frame-{f:06}.png"));
    }
    let cam = &dataset.meta().camera;
    let mut columns: Vec<(&str, ArrayRef)> = vec![
        (keys::IMAGE, images(&pngs, &names)),
        (
            keys::DEPTH,
            nested::<Float32Type>(ep.depth().to_vec(), t, &[h, w]),
        ),
    ];
    if layout.segmentation {
        let seg = if ep.has_segmentation() {
            ep.seg().to_vec()
        } else {
            vec![0; t * h * w]
        };
        columns.push((keys::SEGMENTATION, nested::<UInt16Type>(seg, t, &[h, w])));
    }
    if let Some(k) = layout.segments {
        // Episodes with fewer segments (another embodiment's links) are padded with NaN poses:
        // LeRobot features have one shape.
        let poses = match ep.segment_count() {
            Some(n) => {
                let mut rows = Vec::with_capacity(t * k * POSE_VALUES);
                for frame in ep.segment_pose().chunks_exact(n * POSE_VALUES) {
                    rows.extend_from_slice(frame);
                    rows.resize(rows.len() + (k - n) * POSE_VALUES, f32::NAN);
                }
                rows
            }
            None => vec![f32::NAN; t * k * POSE_VALUES],
        };
        columns.push((
            keys::SEGMENT_POSE,
            nested::<Float32Type>(poses, t, &[k, POSE_VALUES]),
        ));
    }
    let intrinsics = [cam.fx, cam.fy, cam.cx, cam.cy];
    columns.push((
        keys::INTRINSICS,
        vector::<Float64Type>(intrinsics.repeat(t), 4),
    ));
    columns.push((
        keys::CAMERA_POSE,
        vector::<Float64Type>(cam.camera_to_base.repeat(t), 7),
    ));
    // A video of another embodiment has no robot state: NaN rows, like its missing actions.
    let states = if ep.state_dim() > 0 {
        ep.state().to_vec()
    } else {
        vec![f32::NAN; t * layout.state]
    };
    columns.push((keys::STATE, vector::<Float32Type>(states, layout.state)));
    let actions = if ep.action_dim().is_some() {
        ep.action().to_vec()
    } else {
        vec![f32::NAN; t * layout.action]
    };
    columns.push((keys::ACTION, vector::<Float32Type>(actions, layout.action)));
    columns.push((
        keys::TIMESTAMP,
        Arc::new(Float32Array::from_iter_values(
            (0..t).map(|f| (f as f64 / fps) as f32),
        )),
    ));
    let ints = |v: Vec<i64>| -> ArrayRef { Arc::new(Int64Array::from(v)) };
    columns.push((keys::FRAME_INDEX, ints((0..t as i64).collect())));
    columns.push((keys::EPISODE_INDEX, ints(vec![episode as i64; t])));
    columns.push((
        keys::INDEX,
        ints((first as i64..(first + t) as i64).collect()),
    ));
    columns.push((keys::TASK_INDEX, ints(vec![0; t])));
    batch(columns, Some(hf_features(layout)), &path)
}

/// The data files being written: one open file, closed once it reaches the size limit.
struct DataFiles<'a> {
    root: &'a Path,
    limit_bytes: usize,
    chunk: i64,
    file: i64,
    writer: Option<(PathBuf, ArrowWriter<File>)>,
    written: Vec<String>,
}

impl<'a> DataFiles<'a> {
    fn new(root: &'a Path, limit_mb: usize) -> Self {
        Self {
            root,
            limit_bytes: limit_mb.max(1) * 1024 * 1024,
            chunk: 0,
            file: 0,
            writer: None,
            written: Vec::new(),
        }
    }

    /// Appends one episode's rows as a row group; returns the chunk and file it went to.
    fn write(&mut self, batch: &RecordBatch) -> Result<(i64, i64), LerobotError> {
        if self.writer.is_none() {
            let rel = fill_template(DATA_PATH, self.chunk, self.file);
            let path = self.root.join(&rel);
            self.writer = Some((path.clone(), parquet_writer(&path, batch.schema())?));
            self.written.push(rel);
        }
        let at = (self.chunk, self.file);
        let Some((path, writer)) = self.writer.as_mut() else {
            unreachable!("opened above")
        };
        writer
            .write(batch)
            .and_then(|()| writer.flush())
            .map_err(|e| LerobotError::io(path.as_path(), format!("parquet: {e}")))?;
        if writer.bytes_written() >= self.limit_bytes {
            self.close()?;
            self.file += 1;
            if self.file as usize >= CHUNKS_SIZE {
                self.chunk += 1;
                self.file = 0;
            }
        }
        Ok(at)
    }

    fn close(&mut self) -> Result<(), LerobotError> {
        if let Some((path, writer)) = self.writer.take() {
            writer
                .close()
                .map_err(|e| LerobotError::io(&path, format!("parquet: {e}")))?;
        }
        Ok(())
    }

    fn finish(mut self) -> Result<Vec<String>, LerobotError> {
        self.close()?;
        Ok(self.written)
    }
}

/// A snappy-compressed parquet writer (pyarrow's default) for `schema` at `path`.
fn parquet_writer(path: &Path, schema: Arc<Schema>) -> Result<ArrowWriter<File>, LerobotError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| LerobotError::io(dir, e))?;
    }
    let file = File::create(path).map_err(|e| LerobotError::io(path, e))?;
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    ArrowWriter::try_new(file, schema, Some(props))
        .map_err(|e| LerobotError::io(path, format!("parquet: {e}")))
}

/// Writes one record batch as a whole parquet file, with `metadata` in its key-value metadata.
fn write_parquet(
    path: &Path,
    batch: &RecordBatch,
    metadata: &[(&str, String)],
) -> Result<(), LerobotError> {
    let mut writer = parquet_writer(path, batch.schema())?;
    for (k, v) in metadata {
        writer.append_key_value_metadata(KeyValue::new(k.to_string(), v.clone()));
    }
    writer
        .write(batch)
        .and_then(|()| writer.close().map(|_| ()))
        .map_err(|e| LerobotError::io(path, format!("parquet: {e}")))
}

/// Writes pretty JSON (LeRobot's indent of 4) to `root/rel`.
fn write_json(root: &Path, rel: &str, value: &Value) -> Result<(), LerobotError> {
    let path = root.join(rel);
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| LerobotError::io(dir, e))?;
    }
    let mut out = Vec::new();
    let mut ser = serde_json::Serializer::with_formatter(
        &mut out,
        serde_json::ser::PrettyFormatter::with_indent(b"    "),
    );
    serde::Serialize::serialize(value, &mut ser).map_err(|e| LerobotError::io(&path, e))?;
    out.push(b'\n');
    std::fs::write(&path, out).map_err(|e| LerobotError::io(&path, e))
}

/// `meta/tasks.parquet`: the task text as the pandas index (`task`), and `task_index`, with the
/// pandas metadata that makes `pandas.read_parquet` restore that index, as LeRobot reads it.
fn write_tasks(root: &Path, task: &str) -> Result<(), LerobotError> {
    let path = root.join(TASKS_PATH);
    let columns: Vec<(&str, ArrayRef)> = vec![
        ("task_index", Arc::new(Int64Array::from(vec![0i64]))),
        ("task", Arc::new(StringArray::from(vec![task]))),
    ];
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [{
            "name": null, "field_name": null, "pandas_type": "unicode",
            "numpy_type": "object", "metadata": {"encoding": "UTF-8"}
        }],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "skil-lerobot", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0"
    });
    let b = batch(columns, None, &path)?;
    let schema = b
        .schema()
        .as_ref()
        .clone()
        .with_metadata(HashMap::from([("pandas".into(), pandas.to_string())]));
    let b = b
        .with_schema(Arc::new(schema))
        .map_err(|e| LerobotError::io(&path, format!("arrow batch: {e}")))?;
    write_parquet(&path, &b, &[])
}

/// Statistics of the features LeRobot normalises: the image, depth, state and action.
#[derive(Clone)]
struct FeatureStats {
    image: ImageStats,
    depth: MomentStats,
    state: VectorStats,
    action: VectorStats,
}

impl FeatureStats {
    fn new(layout: &Layout) -> Self {
        Self {
            image: ImageStats::default(),
            depth: MomentStats::new(1),
            state: VectorStats::new(layout.state),
            action: VectorStats::new(layout.action),
        }
    }

    fn add_episode(&mut self, ep: &EpisodeData) {
        self.image.push(ep.rgb(), ep.frames());
        self.depth.push(ep.depth(), 1);
        self.state.push(ep.state());
        if ep.action_dim().is_some() {
            self.action.push(ep.action());
        }
    }

    fn extend(&mut self, other: &Self) {
        self.image.extend(&other.image);
        self.depth.extend(&other.depth);
        self.state.extend(&other.state);
        self.action.extend(&other.action);
    }

    /// Per feature, LeRobot's statistics (as `stats.json` holds them).
    fn entries(&self) -> Vec<(&'static str, Value)> {
        [
            (keys::IMAGE, self.image.to_json()),
            (keys::DEPTH, self.depth.to_json()),
            (keys::STATE, self.state.to_json()),
            (keys::ACTION, self.action.to_json()),
        ]
        .into_iter()
        .filter_map(|(k, v)| Some((k, v?)))
        .collect()
    }

    fn to_json(&self) -> Value {
        Value::Object(
            self.entries()
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
        )
    }
}

/// The columns of `meta/episodes/…parquet`, one entry per episode.
#[derive(Default)]
struct EpisodeRows {
    index: Vec<i64>,
    length: Vec<i64>,
    data_chunk: Vec<i64>,
    data_file: Vec<i64>,
    from: Vec<i64>,
    to: Vec<i64>,
    /// `stats/<feature>/<stat>` → one JSON value per episode (null where it has none).
    stats: BTreeMap<String, Vec<Value>>,
    embodiment: Vec<String>,
    has_actions: Vec<bool>,
    has_state: Vec<bool>,
    has_segmentation: Vec<bool>,
    has_segment_poses: Vec<bool>,
    labels: Vec<Option<String>>,
    seed: Vec<Option<u64>>,
    situation: Vec<Option<i64>>,
    split: Vec<Option<String>>,
    success: Vec<Option<bool>>,
}

impl EpisodeRows {
    fn push(
        &mut self,
        e: &EpisodeMeta,
        ep: &EpisodeData,
        first: usize,
        (chunk, file): (i64, i64),
        stats: &FeatureStats,
    ) {
        let n = self.index.len();
        self.index.push(e.index as i64);
        self.length.push(ep.frames() as i64);
        self.data_chunk.push(chunk);
        self.data_file.push(file);
        self.from.push(first as i64);
        self.to.push((first + ep.frames()) as i64);
        for (feature, v) in stats.entries() {
            if let Value::Object(m) = v {
                for (stat, value) in m {
                    let column = self
                        .stats
                        .entry(format!("stats/{feature}/{stat}"))
                        .or_default();
                    column.resize(n, Value::Null);
                    column.push(value);
                }
            }
        }
        self.embodiment.push(e.embodiment.clone());
        self.has_actions.push(e.has_actions);
        self.has_state.push(e.has_state);
        self.has_segmentation.push(e.has_segmentation);
        self.has_segment_poses.push(ep.segment_count().is_some());
        self.labels.push(
            e.labels
                .as_ref()
                .and_then(|l| serde_json::to_string(l).ok()),
        );
        self.seed.push(e.seed);
        self.situation.push(e.situation.map(i64::from));
        self.split.push(e.split.clone());
        self.success.push(e.success);
    }
}

/// `meta/episodes/chunk-000/file-000.parquet`.
fn write_episodes(root: &Path, rows: &EpisodeRows, task: &str) -> Result<(), LerobotError> {
    let path = root.join(episodes_file(0, 0));
    let n = rows.index.len();
    let ints = |v: &[i64]| -> ArrayRef { Arc::new(Int64Array::from(v.to_vec())) };
    let tasks: ArrayRef = Arc::new(
        ListArray::try_new(
            Arc::new(Field::new("item", DataType::Utf8, true)),
            OffsetBuffer::from_lengths(std::iter::repeat_n(1, n)),
            Arc::new(StringArray::from(vec![task; n])),
            None,
        )
        .map_err(|e| LerobotError::io(&path, format!("arrow: {e}")))?,
    );
    let mut columns: Vec<(String, ArrayRef)> = vec![
        ("episode_index".into(), ints(&rows.index)),
        ("tasks".into(), tasks),
        ("length".into(), ints(&rows.length)),
        ("data/chunk_index".into(), ints(&rows.data_chunk)),
        ("data/file_index".into(), ints(&rows.data_file)),
        ("dataset_from_index".into(), ints(&rows.from)),
        ("dataset_to_index".into(), ints(&rows.to)),
        ("meta/episodes/chunk_index".into(), ints(&vec![0; n])),
        ("meta/episodes/file_index".into(), ints(&vec![0; n])),
    ];
    for (name, values) in &rows.stats {
        let mut values = values.clone();
        values.resize(n, Value::Null);
        columns.push((name.clone(), json_f64_lists(&values)));
    }
    let strings = |v: Vec<Option<String>>| -> ArrayRef { Arc::new(StringArray::from(v)) };
    let bools = |v: &[Option<bool>]| -> ArrayRef { Arc::new(BooleanArray::from(v.to_vec())) };
    let all = |v: &[bool]| v.iter().map(|&b| Some(b)).collect::<Vec<_>>();
    columns.push((
        "skil/embodiment".into(),
        strings(rows.embodiment.iter().cloned().map(Some).collect()),
    ));
    columns.push(("skil/has_actions".into(), bools(&all(&rows.has_actions))));
    columns.push(("skil/has_state".into(), bools(&all(&rows.has_state))));
    columns.push((
        "skil/has_segmentation".into(),
        bools(&all(&rows.has_segmentation)),
    ));
    columns.push((
        "skil/has_segment_poses".into(),
        bools(&all(&rows.has_segment_poses)),
    ));
    columns.push(("skil/labels".into(), strings(rows.labels.clone())));
    columns.push((
        "skil/seed".into(),
        Arc::new(UInt64Array::from(rows.seed.clone())),
    ));
    columns.push((
        "skil/situation".into(),
        Arc::new(Int64Array::from(rows.situation.clone())),
    ));
    columns.push(("skil/split".into(), strings(rows.split.clone())));
    columns.push(("skil/success".into(), bools(&rows.success)));
    let columns = columns
        .iter()
        .map(|(k, v)| (k.as_str(), v.clone()))
        .collect();
    write_parquet(&path, &batch(columns, None, &path)?, &[])
}

/// A column of nested float lists from JSON values of one shape (`[D]` or `[3, 1, 1]`); a
/// null value is a null row.
fn json_f64_lists(values: &[Value]) -> ArrayRef {
    fn shape(v: &Value) -> Vec<usize> {
        match v {
            Value::Array(a) => {
                let mut s = vec![a.len()];
                s.extend(a.first().map(shape).unwrap_or_default());
                s
            }
            _ => Vec::new(),
        }
    }
    fn flatten(v: &Value, out: &mut Vec<f64>) {
        match v {
            Value::Array(a) => a.iter().for_each(|x| flatten(x, out)),
            other => out.push(other.as_f64().unwrap_or(f64::NAN)),
        }
    }
    let shape = values
        .iter()
        .find(|v| !v.is_null())
        .map(shape)
        .unwrap_or(vec![1]);
    let per_row: usize = shape.iter().product();
    let mut flat = Vec::with_capacity(values.len() * per_row);
    for v in values {
        if v.is_null() {
            flat.extend(std::iter::repeat_n(f64::NAN, per_row));
        } else {
            flatten(v, &mut flat);
        }
    }
    nested::<Float64Type>(flat, values.len(), &shape)
}
