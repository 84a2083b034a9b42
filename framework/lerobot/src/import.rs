//! `skil dataset import`: a LeRobot v3 dataset as a SKIL dataset.
//!
//! Reads `meta/info.json` (a v3 codebase version, the features), the episode metadata under
//! `meta/episodes/`, `meta/tasks.parquet` and the data files the episodes name. The image comes
//! from an image feature (PNG or JPEG inside the parquet); video features need a decoder this
//! build does not have, and are refused with that said. SKIL lifts keypoints to 3-D, so the
//! depth feature and the camera model (from the exported camera features, or given) are
//! required. A dataset SKIL exported carries its `meta.json` in `info.json`'s `skil` record and
//! the `skil/*` episode columns, and comes back bit for bit.
//!
//! Everything is checked before anything is written where it can be: the output is assembled in
//! a staging folder and renamed into place only when complete (see [`crate::output`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};

use arrow_array::cast::AsArray;
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use sha2::{Digest, Sha256};
use skil_core::types::{POSE_VALUES, SegmentLabels};
use skil_dataset::{
    CameraMeta, DatasetHeader, DatasetMeta, DatasetWriter, EpisodeData, EpisodeInfo,
};

use super::LerobotError;
use super::columns::{Leaf, image_bytes, row_values};
use super::info::{EPISODES_DIR, Feature, INFO_PATH, Info, TASKS_PATH, keys};
use super::output::Staging;

/// What an import needs that a foreign dataset may not say.
#[derive(Debug, Clone, Default)]
pub struct ImportOptions {
    /// The image feature to take frames from; default: `observation.image`, else the only image
    /// feature.
    pub camera: Option<String>,
    /// The depth feature; default `observation.depth`.
    pub depth: Option<String>,
    /// Pinhole intrinsics `[fx, fy, cx, cy]` in pixels, when the dataset has no
    /// `observation.camera.intrinsics`.
    pub intrinsics: Option<[f64; 4]>,
    /// Camera pose in the robot base frame `[x, y, z, qw, qx, qy, qz]`, when the dataset has no
    /// `observation.camera.pose`.
    pub camera_pose: Option<[f64; 7]>,
    /// Robot plugin name, when the dataset's `robot_type` is not one.
    pub robot: Option<String>,
    /// Task name; default the dataset folder's name.
    pub task: Option<String>,
}

/// Where each SKIL tensor comes from in the LeRobot dataset.
struct Plan {
    image: String,
    depth: String,
    depth_shape: Vec<usize>,
    segmentation: bool,
    segments: Option<usize>,
    state: usize,
    action: usize,
    camera_features: bool,
}

impl Plan {
    fn new(info: &Info, path: &Path, options: &ImportOptions) -> Result<Self, LerobotError> {
        let feature = |key: &str| info.features.get(key);
        let field = |key: &str| format!("features.{key}");
        let image = match &options.camera {
            Some(k) => k.clone(),
            None if feature(keys::IMAGE).is_some() => keys::IMAGE.to_string(),
            None => {
                let cameras: Vec<&String> = info
                    .features
                    .iter()
                    .filter(|(_, f)| f.dtype == "image" || f.dtype == "video")
                    .map(|(k, _)| k)
                    .collect();
                match cameras.as_slice() {
                    [one] => (*one).clone(),
                    [] => {
                        return Err(LerobotError::schema(
                            path,
                            "features",
                            "no image or video feature; SKIL needs camera frames",
                        ));
                    }
                    many => {
                        return Err(LerobotError::schema(
                            path,
                            "features",
                            format!("several cameras ({many:?}); choose one"),
                        ));
                    }
                }
            }
        };
        let image_feature = feature(&image)
            .ok_or_else(|| LerobotError::schema(path, field(&image), "no such feature"))?;
        match image_feature.dtype.as_str() {
            "image" => {}
            "video" => {
                return Err(LerobotError::Unsupported {
                    path: path.to_path_buf(),
                    field: field(&image),
                    message: "a video feature (frames in mp4 files); this build has no video \
                              decoder, so it reads image features only: convert the dataset to \
                              images (LeRobot datasets recorded with `video=False`), or choose \
                              an image feature"
                        .into(),
                });
            }
            other => {
                return Err(LerobotError::schema(
                    path,
                    format!("{}.dtype", field(&image)),
                    format!("\"{other}\", expected \"image\""),
                ));
            }
        }
        let depth = options
            .depth
            .clone()
            .unwrap_or_else(|| keys::DEPTH.to_string());
        let depth_feature = feature(&depth).ok_or_else(|| {
            LerobotError::schema(
                path,
                field(&depth),
                "missing: SKIL lifts keypoints to 3-D with a depth image per frame \
                 (float32 [height, width], metres); name the dataset's depth feature",
            )
        })?;
        numeric(depth_feature, &depth, 2, path)?;
        let vector = |key: &str| -> Result<usize, LerobotError> {
            let f = feature(key).ok_or_else(|| {
                LerobotError::schema(
                    path,
                    field(key),
                    "missing (SKIL trains on the state and the action)",
                )
            })?;
            numeric(f, key, 1, path)?;
            Ok(f.shape[0])
        };
        let segments = match feature(keys::SEGMENT_POSE) {
            Some(f) => {
                numeric(f, keys::SEGMENT_POSE, 2, path)?;
                if f.shape[1] != POSE_VALUES {
                    return Err(LerobotError::schema(
                        path,
                        format!("{}.shape", field(keys::SEGMENT_POSE)),
                        format!("{:?}, expected [K, {POSE_VALUES}]", f.shape),
                    ));
                }
                Some(f.shape[0])
            }
            None => None,
        };
        let camera_features =
            feature(keys::INTRINSICS).is_some() && feature(keys::CAMERA_POSE).is_some();
        if info.skil.is_none()
            && !camera_features
            && (options.intrinsics.is_none() || options.camera_pose.is_none())
        {
            return Err(LerobotError::schema(
                path,
                field(keys::INTRINSICS),
                format!(
                    "missing, as is `{}`: SKIL needs the camera model; give the intrinsics \
                     [fx, fy, cx, cy] and the camera pose in the robot base frame \
                     [x, y, z, qw, qx, qy, qz]",
                    field(keys::CAMERA_POSE)
                ),
            ));
        }
        Ok(Self {
            image,
            depth,
            depth_shape: depth_feature.shape.clone(),
            segmentation: feature(keys::SEGMENTATION).is_some(),
            segments,
            state: vector(keys::STATE)?,
            action: vector(keys::ACTION)?,
            camera_features,
        })
    }
}

/// Checks that `f` is a numeric feature of `rank` dimensions.
fn numeric(f: &Feature, key: &str, rank: usize, path: &Path) -> Result<(), LerobotError> {
    let numeric_types = [
        "float32", "float64", "float16", "uint8", "uint16", "int32", "int64",
    ];
    if !numeric_types.contains(&f.dtype.as_str()) {
        return Err(LerobotError::schema(
            path,
            format!("features.{key}.dtype"),
            format!("\"{}\", expected a numeric type", f.dtype),
        ));
    }
    if f.shape.len() != rank || f.shape.contains(&0) {
        return Err(LerobotError::schema(
            path,
            format!("features.{key}.shape"),
            format!("{:?}, expected {rank} non-zero dimensions", f.shape),
        ));
    }
    Ok(())
}

/// One row of the episode metadata.
#[derive(Debug, Clone)]
struct EpisodeRow {
    index: i64,
    length: usize,
    data: (i64, i64),
    task: Option<String>,
    info: EpisodeInfo,
    has_actions: bool,
    /// False for a video of another embodiment (no robot state either).
    has_state: bool,
    has_segmentation: bool,
    has_segment_poses: bool,
}

/// Parquet files of a folder tree, sorted by path.
fn parquet_files(dir: &Path) -> Result<Vec<PathBuf>, LerobotError> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).map_err(|e| LerobotError::io(&d, e))? {
            let p = entry.map_err(|e| LerobotError::io(&d, e))?.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "parquet") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// All record batches of a parquet file.
fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, LerobotError> {
    let file = File::open(path).map_err(|e| LerobotError::io(path, e))?;
    let unreadable = |e: &dyn std::fmt::Display| {
        LerobotError::schema(path, "(file)", format!("not a readable parquet file: {e}"))
    };
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| unreadable(&e))?;
    reader
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| unreadable(&e))
}

/// Column `name` of `batch`, or an error naming the file and the column.
fn column<'a>(
    batch: &'a RecordBatch,
    name: &str,
    path: &Path,
) -> Result<&'a dyn Array, LerobotError> {
    batch
        .column_by_name(name)
        .map(|c| c.as_ref())
        .ok_or_else(|| LerobotError::schema(path, name, "missing column"))
}

/// All values of a scalar column.
fn scalars<T: Leaf>(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<T>, LerobotError> {
    let mut out = Vec::with_capacity(batch.num_rows());
    T::extend(column(batch, name, path)?, &mut out)
        .map_err(|e| LerobotError::schema(path, name, e))?;
    Ok(out)
}

/// Values of an optional nullable column: `None` per row where null or absent.
fn optional<T>(
    batch: &RecordBatch,
    name: &str,
    row: usize,
    get: impl Fn(&dyn Array, usize) -> Option<T>,
) -> Option<T> {
    let c = batch.column_by_name(name)?;
    if c.is_null(row) {
        None
    } else {
        get(c.as_ref(), row)
    }
}

fn string_at(c: &dyn Array, row: usize) -> Option<String> {
    match c.data_type() {
        DataType::Utf8 => Some(c.as_string::<i32>().value(row).to_string()),
        DataType::LargeUtf8 => Some(c.as_string::<i64>().value(row).to_string()),
        _ => None,
    }
}

fn bool_at(c: &dyn Array, row: usize) -> Option<bool> {
    c.as_boolean_opt().map(|b| b.value(row))
}

fn int_at(c: &dyn Array, row: usize) -> Option<i128> {
    let mut v: Vec<i128> = Vec::new();
    i128::extend(&c.slice(row, 1), &mut v).ok()?;
    v.first().copied()
}

/// The episode metadata under `meta/episodes/`, sorted by episode index.
fn read_episodes(root: &Path, robot: &str) -> Result<Vec<EpisodeRow>, LerobotError> {
    let dir = root.join(EPISODES_DIR);
    if !dir.is_dir() {
        return Err(LerobotError::schema(
            &dir,
            "(folder)",
            "missing: a v3 dataset lists its episodes here",
        ));
    }
    let mut rows = Vec::new();
    for path in parquet_files(&dir)? {
        for batch in read_parquet(&path)? {
            let index = scalars::<i64>(&batch, "episode_index", &path)?;
            let length = scalars::<i64>(&batch, "length", &path)?;
            let chunk = scalars::<i64>(&batch, "data/chunk_index", &path)?;
            let file = scalars::<i64>(&batch, "data/file_index", &path)?;
            for r in 0..batch.num_rows() {
                let length = usize::try_from(length[r])
                    .ok()
                    .filter(|&l| l > 0)
                    .ok_or_else(|| {
                        LerobotError::schema(
                            &path,
                            "length",
                            format!("episode {}: {} frames", index[r], length[r]),
                        )
                    })?;
                let task = optional(&batch, "tasks", r, |c, r| {
                    let list = c.as_list_opt::<i32>()?.value(r);
                    string_at(list.as_ref(), 0).filter(|_| !list.is_empty())
                });
                let labels = match optional(&batch, "skil/labels", r, string_at) {
                    Some(json) => {
                        Some(serde_json::from_str::<SegmentLabels>(&json).map_err(|e| {
                            LerobotError::schema(
                                &path,
                                "skil/labels",
                                format!("episode {}: {e}", index[r]),
                            )
                        })?)
                    }
                    None => None,
                };
                let info = EpisodeInfo {
                    embodiment: optional(&batch, "skil/embodiment", r, string_at)
                        .unwrap_or_else(|| robot.to_string()),
                    seed: optional(&batch, "skil/seed", r, int_at)
                        .and_then(|v| u64::try_from(v).ok()),
                    split: optional(&batch, "skil/split", r, string_at),
                    situation: optional(&batch, "skil/situation", r, int_at)
                        .and_then(|v| u8::try_from(v).ok()),
                    success: optional(&batch, "skil/success", r, bool_at),
                    labels,
                };
                rows.push(EpisodeRow {
                    index: index[r],
                    length,
                    data: (chunk[r], file[r]),
                    task,
                    info,
                    has_actions: optional(&batch, "skil/has_actions", r, bool_at).unwrap_or(true),
                    has_state: optional(&batch, "skil/has_state", r, bool_at).unwrap_or(true),
                    has_segmentation: optional(&batch, "skil/has_segmentation", r, bool_at)
                        .unwrap_or(true),
                    has_segment_poses: optional(&batch, "skil/has_segment_poses", r, bool_at)
                        .unwrap_or(true),
                });
            }
        }
    }
    rows.sort_by_key(|e| e.index);
    if let Some(w) = rows.windows(2).find(|w| w[0].index == w[1].index) {
        return Err(LerobotError::schema(
            &dir,
            "episode_index",
            format!("episode {} is listed twice", w[0].index),
        ));
    }
    Ok(rows)
}

/// Task texts of `meta/tasks.parquet` by task index.
fn read_tasks(root: &Path) -> Result<BTreeMap<i64, String>, LerobotError> {
    let path = root.join(TASKS_PATH);
    let mut out = BTreeMap::new();
    for batch in read_parquet(&path)? {
        let index = scalars::<i64>(&batch, "task_index", &path)?;
        // pandas keeps the index (the task text) as a column named `task`, or
        // `__index_level_0__` when it was unnamed.
        let text = batch
            .column_by_name("task")
            .or_else(|| batch.column_by_name("__index_level_0__"))
            .ok_or_else(|| {
                LerobotError::schema(&path, "task", "missing column (the task texts)")
            })?;
        for (r, &i) in index.iter().enumerate() {
            let t = string_at(text.as_ref(), r).ok_or_else(|| {
                LerobotError::schema(&path, "task", format!("row {r} is not a string"))
            })?;
            out.insert(i, t);
        }
    }
    Ok(out)
}

/// The frames of one episode as they arrive.
struct Assembly {
    row: EpisodeRow,
    episode: EpisodeData,
    poses: Vec<f32>,
}

/// Reads the LeRobot v3 dataset in `src` into a new SKIL dataset in `out` (which must not exist
/// or be empty). Returns the written dataset's metadata.
pub fn import(
    src: &Path,
    out: &Path,
    options: &ImportOptions,
) -> Result<DatasetMeta, LerobotError> {
    let info_path = src.join(INFO_PATH);
    let info = Info::read(src)?;
    let plan = Plan::new(&info, &info_path, options)?;
    let robot = options
        .robot
        .clone()
        .or_else(|| info.skil.as_ref().map(|s| s.robot.clone()))
        .or_else(|| info.robot_type.clone())
        .ok_or_else(|| {
            LerobotError::schema(&info_path, "robot_type", "missing; name the robot plugin")
        })?;
    let episodes = read_episodes(src, &robot)?;
    if episodes.len() != info.total_episodes {
        return Err(LerobotError::schema(
            &info_path,
            "total_episodes",
            format!(
                "{} but `{EPISODES_DIR}` lists {}",
                info.total_episodes,
                episodes.len()
            ),
        ));
    }
    let tasks = read_tasks(src)?;
    let staging = Staging::new(out)?;
    let mut writer: Option<DatasetWriter> = None;
    let mut header = info.skil.as_ref().map(|s| DatasetHeader {
        spec_hash: s.spec_hash.clone(),
        task: s.task.clone(),
        robot: s.robot.clone(),
        camera: s.camera.clone(),
        dims: s.dims,
        fps: s.fps,
        task_text: s.task_text.clone(),
    });
    let info_bytes = std::fs::read(&info_path).map_err(|e| LerobotError::io(&info_path, e))?;
    let foreign_hash: String = Sha256::digest(&info_bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let task_name = options.task.clone().unwrap_or_else(|| {
        src.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("lerobot")
            .to_string()
    });

    // Episodes are read file by file and written in order as each completes.
    let position: BTreeMap<i64, usize> = episodes
        .iter()
        .enumerate()
        .map(|(i, e)| (e.index, i))
        .collect();
    let mut files: Vec<(i64, i64)> = Vec::new();
    for e in &episodes {
        if !files.contains(&e.data) {
            files.push(e.data);
        }
    }
    let mut open: BTreeMap<usize, Assembly> = BTreeMap::new();
    let mut done: BTreeMap<usize, Assembly> = BTreeMap::new();
    let mut next = 0usize;
    for (chunk, file) in files {
        let path = src.join(info.data_file(chunk, file));
        for batch in read_parquet(&path)? {
            let ep_index = scalars::<i64>(&batch, keys::EPISODE_INDEX, &path)?;
            let frame_index = scalars::<i64>(&batch, keys::FRAME_INDEX, &path)?;
            for r in 0..batch.num_rows() {
                let Some(&pos) = position.get(&ep_index[r]) else {
                    return Err(LerobotError::schema(
                        &path,
                        keys::EPISODE_INDEX,
                        format!(
                            "row {r}: episode {} is not in `{EPISODES_DIR}`",
                            ep_index[r]
                        ),
                    ));
                };
                if done.contains_key(&pos) || pos < next {
                    return Err(LerobotError::schema(
                        &path,
                        keys::EPISODE_INDEX,
                        format!(
                            "row {r}: more frames of episode {} than its length",
                            ep_index[r]
                        ),
                    ));
                }
                // Each frame is decoded once: the first one also sizes the camera.
                let img = decode(&batch, r, &plan, &path)?;
                if let std::collections::btree_map::Entry::Vacant(slot) = open.entry(pos) {
                    if header.is_none() {
                        let camera = camera_meta(&img, &batch, r, &plan, options, &path)?;
                        header = Some(DatasetHeader {
                            spec_hash: foreign_hash.clone(),
                            task: task_name.clone(),
                            robot: robot.clone(),
                            camera,
                            dims: skil_dataset::Dims {
                                action: plan.action,
                                state: plan.state,
                            },
                            fps: Some(info.fps),
                            task_text: episodes[pos]
                                .task
                                .clone()
                                .or_else(|| tasks.values().next().cloned()),
                        });
                    }
                    let h = header.as_ref().expect("set above");
                    let row = episodes[pos].clone();
                    let episode = EpisodeData::new(
                        h.camera.width,
                        h.camera.height,
                        if row.has_state { plan.state } else { 0 },
                        row.has_actions.then_some(plan.action),
                        plan.segmentation && row.has_segmentation,
                    );
                    slot.insert(Assembly {
                        row,
                        episode,
                        poses: Vec::new(),
                    });
                }
                let a = open.get_mut(&pos).expect("inserted above");
                let want = a.episode.frames() as i64;
                if frame_index[r] != want {
                    return Err(LerobotError::schema(
                        &path,
                        keys::FRAME_INDEX,
                        format!(
                            "row {r}: frame {} of episode {} where frame {want} comes next",
                            frame_index[r], ep_index[r]
                        ),
                    ));
                }
                push_row(a, &img, &batch, r, &plan, &path)?;
                if a.episode.frames() == a.row.length {
                    let a = open.remove(&pos).expect("present");
                    done.insert(pos, a);
                }
            }
        }
        while let Some(a) = done.remove(&next) {
            let h = header.clone().expect("set with the first frame");
            let w = match writer.as_mut() {
                Some(w) => w,
                None => writer.insert(DatasetWriter::create(staging.path(), h, false)?),
            };
            let mut a = a;
            if plan.segments.is_some() && a.row.has_segment_poses {
                let k = plan.segments.unwrap_or(0);
                let (k, poses) = without_padding(k, std::mem::take(&mut a.poses));
                a.episode.set_segment_poses(k, poses)?;
            }
            w.write_episode(&a.episode, a.row.info.clone())?;
            next += 1;
        }
    }
    if let Some((_, a)) = open.iter().next() {
        return Err(LerobotError::schema(
            src.join(info.data_file(a.row.data.0, a.row.data.1)),
            keys::FRAME_INDEX,
            format!(
                "episode {} has {} of its {} frames",
                a.row.index,
                a.episode.frames(),
                a.row.length
            ),
        ));
    }
    if next != episodes.len() {
        let missing = &episodes[next];
        return Err(LerobotError::schema(
            src.join(info.data_file(missing.data.0, missing.data.1)),
            keys::EPISODE_INDEX,
            format!("no frames of episode {}", missing.index),
        ));
    }
    let writer = writer.ok_or_else(|| {
        LerobotError::schema(&info_path, "total_episodes", "the dataset has no episodes")
    })?;
    let meta = writer.finish();
    staging.commit()?;
    Ok(meta)
}

/// The image of row `row`, decoded.
fn decode(
    batch: &RecordBatch,
    row: usize,
    plan: &Plan,
    path: &Path,
) -> Result<image::RgbImage, LerobotError> {
    let c = column(batch, &plan.image, path)?;
    let bytes = image_bytes(c, row).map_err(|e| LerobotError::schema(path, &plan.image, e))?;
    image::load_from_memory(bytes)
        .map(|i| i.to_rgb8())
        .map_err(|e| {
            LerobotError::schema(
                path,
                &plan.image,
                format!("row {row}: not a PNG or JPEG image: {e}"),
            )
        })
}

/// The camera model: the dataset's camera features at its first frame, else the options.
fn camera_meta(
    first: &image::RgbImage,
    batch: &RecordBatch,
    row: usize,
    plan: &Plan,
    options: &ImportOptions,
    path: &Path,
) -> Result<CameraMeta, LerobotError> {
    let (k, pose) = if plan.camera_features
        && options.intrinsics.is_none()
        && options.camera_pose.is_none()
    {
        let mut k = Vec::new();
        let mut p = Vec::new();
        row_values::<f64>(column(batch, keys::INTRINSICS, path)?, row, &[4], &mut k)
            .map_err(|e| LerobotError::schema(path, keys::INTRINSICS, e))?;
        row_values::<f64>(column(batch, keys::CAMERA_POSE, path)?, row, &[7], &mut p)
            .map_err(|e| LerobotError::schema(path, keys::CAMERA_POSE, e))?;
        (
            [k[0], k[1], k[2], k[3]],
            [p[0], p[1], p[2], p[3], p[4], p[5], p[6]],
        )
    } else {
        match (options.intrinsics, options.camera_pose) {
            (Some(k), Some(p)) => (k, p),
            _ => {
                return Err(LerobotError::schema(
                    path,
                    keys::INTRINSICS,
                    "give both the intrinsics and the camera pose, or neither to use the dataset's",
                ));
            }
        }
    };
    Ok(CameraMeta {
        camera_to_base: pose,
        cx: k[2],
        cy: k[3],
        fx: k[0],
        fy: k[1],
        height: first.height(),
        width: first.width(),
    })
}

/// Appends row `r` of `batch` (its image `img` decoded) to the episode being assembled.
fn push_row(
    a: &mut Assembly,
    img: &image::RgbImage,
    batch: &RecordBatch,
    r: usize,
    plan: &Plan,
    path: &Path,
) -> Result<(), LerobotError> {
    let (w, h) = (a.episode.width(), a.episode.height());
    if (img.width(), img.height()) != (w, h) {
        return Err(LerobotError::schema(
            path,
            &plan.image,
            format!(
                "row {r}: a {}×{} image in a {w}×{h} episode",
                img.width(),
                img.height()
            ),
        ));
    }
    if plan.depth_shape != [h as usize, w as usize] {
        return Err(LerobotError::schema(
            path,
            &plan.depth,
            format!("shape {:?} but the images are {h}×{w}", plan.depth_shape),
        ));
    }
    let values = |key: &str, shape: &[usize]| -> Result<Vec<f32>, LerobotError> {
        let mut v = Vec::new();
        row_values::<f32>(column(batch, key, path)?, r, shape, &mut v)
            .map_err(|e| LerobotError::schema(path, key, e))?;
        Ok(v)
    };
    let depth = values(&plan.depth, &plan.depth_shape)?;
    let state = if a.episode.state_dim() > 0 {
        values(keys::STATE, &[plan.state])?
    } else {
        Vec::new()
    };
    let action = match a.episode.action_dim() {
        Some(n) => Some(values(keys::ACTION, &[n])?),
        None => None,
    };
    let seg = if a.episode.has_segmentation() {
        let mut v: Vec<u16> = Vec::new();
        row_values::<u16>(
            column(batch, keys::SEGMENTATION, path)?,
            r,
            &plan.depth_shape,
            &mut v,
        )
        .map_err(|e| LerobotError::schema(path, keys::SEGMENTATION, e))?;
        Some(v)
    } else {
        None
    };
    if let Some(k) = plan.segments.filter(|_| a.row.has_segment_poses) {
        a.poses
            .extend(values(keys::SEGMENT_POSE, &[k, POSE_VALUES])?);
    }
    a.episode
        .push_raw(
            img.as_raw(),
            &depth,
            seg.as_deref(),
            &state,
            action.as_deref(),
        )
        .map_err(LerobotError::from)
}

/// Segment poses `[T, k, 7]` without the trailing segments that are NaN in every frame: the
/// padding an export adds to episodes of an embodiment with fewer links than the widest.
fn without_padding(k: usize, rows: Vec<f32>) -> (usize, Vec<f32>) {
    let row = k * POSE_VALUES;
    if row == 0 || !rows.len().is_multiple_of(row) {
        return (k, rows);
    }
    let used = (0..k)
        .rev()
        .find(|&s| {
            rows.chunks_exact(row).any(|frame| {
                frame[s * POSE_VALUES..(s + 1) * POSE_VALUES]
                    .iter()
                    .any(|v| !v.is_nan())
            })
        })
        .map_or(k, |s| s + 1);
    if used == k {
        return (k, rows);
    }
    let trimmed = rows
        .chunks_exact(row)
        .flat_map(|frame| frame[..used * POSE_VALUES].iter().copied())
        .collect();
    (used, trimmed)
}
