"""Reference reader and writer of LeRobot v3 datasets, for checking SKIL's export and import.

``check DIR`` reads a dataset with pyarrow and pandas and checks it against the layout LeRobot's
v3 code writes and reads (``lerobot/datasets/utils.py``, ``feature_utils.py``, ``io_utils.py``):
``meta/info.json`` and its features, the arrow type of every data column as Hugging Face
``datasets`` stores that feature, the episode and task tables, ``meta/stats.json`` shapes, and
the frame indices, episode ranges and timestamps. Images are decoded with Pillow. When the
``lerobot`` package is importable, its ``LeRobotDataset`` also loads the dataset. Prints a JSON
summary; exits non-zero with the first problem found.

``rewrite SRC OUT`` writes SRC again the way LeRobot's own writer lays a dataset out (pandas
frames for the episode and task tables, variable-length lists, JPEG images, no camera features
and none of SKIL's ``skil`` records), so that SKIL's import is tried on a dataset it did not
write.

Needs ``pip install pyarrow pandas pillow`` (the ``lerobot`` extra of ``python/``).
"""

from __future__ import annotations

import argparse
import io
import json
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image

INFO = "meta/info.json"
STATS = "meta/stats.json"
TASKS = "meta/tasks.parquet"
EPISODES = "meta/episodes"
INFO_KEYS = {
    "codebase_version": str,
    "fps": int,
    "features": dict,
    "total_episodes": int,
    "total_frames": int,
    "total_tasks": int,
    "chunks_size": int,
    "data_path": str,
}
DEFAULT_FEATURES = ("timestamp", "frame_index", "episode_index", "index", "task_index")
EPISODE_COLUMNS = (
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
    "meta/episodes/chunk_index",
    "meta/episodes/file_index",
)
STAT_KEYS = ("min", "max", "mean", "std", "count")


class SchemaError(Exception):
    """The dataset does not follow LeRobot's v3 layout."""


def fail(where: str, message: str) -> None:
    """Raises a SchemaError naming the file or field."""
    raise SchemaError(f"{where}: {message}")


def arrow_type_ok(feature: dict, t: pa.DataType) -> bool:
    """Whether ``t`` is how ``datasets`` stores a LeRobot feature (as in feature_utils.py)."""
    dtype, shape = feature["dtype"], tuple(feature["shape"])
    if dtype == "image":
        return (
            pa.types.is_struct(t)
            and {t.field(i).name for i in range(t.num_fields)} >= {"bytes", "path"}
            and pa.types.is_binary(t.field("bytes").type)
        )
    leaf = t
    for _ in range(0 if shape == (1,) else len(shape)):
        if not (pa.types.is_list(leaf) or pa.types.is_fixed_size_list(leaf)):
            return False
        leaf = leaf.value_type
    return str(leaf) == {"float32": "float", "float64": "double"}.get(dtype, dtype)


def check_info(root: Path) -> dict:
    """Reads meta/info.json and checks its keys and features."""
    info = json.loads((root / INFO).read_text())
    for key, kind in INFO_KEYS.items():
        if not isinstance(info.get(key), kind):
            fail(f"{INFO}: {key}", f"missing or not {kind.__name__}: {info.get(key)!r}")
    if not info["codebase_version"].startswith("v3."):
        fail(f"{INFO}: codebase_version", info["codebase_version"])
    for name in DEFAULT_FEATURES:
        if name not in info["features"]:
            fail(f"{INFO}: features", f"LeRobot's default feature {name} is missing")
    for name, f in info["features"].items():
        if not {"dtype", "shape"} <= set(f) or not isinstance(f["shape"], list):
            fail(f"{INFO}: features.{name}", f"needs dtype and a shape list: {f}")
    return info


def check_tables(root: Path, info: dict) -> pd.DataFrame:
    """Checks the task and episode tables; returns the episodes."""
    tasks = pd.read_parquet(root / TASKS)
    if tasks.index.name != "task" or "task_index" not in tasks.columns:
        fail(TASKS, f"expected index 'task' and column task_index, got {tasks.index.name!r}")
    if len(tasks) != info["total_tasks"]:
        fail(TASKS, f"{len(tasks)} tasks, info says {info['total_tasks']}")
    files = sorted((root / EPISODES).rglob("*.parquet"))
    if not files:
        fail(EPISODES, "no episode files")
    episodes = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
    for c in EPISODE_COLUMNS:
        if c not in episodes.columns:
            fail(EPISODES, f"missing column {c}")
    if len(episodes) != info["total_episodes"]:
        fail(EPISODES, f"{len(episodes)} episodes, info says {info['total_episodes']}")
    for _, e in episodes.iterrows():
        for t in e["tasks"]:
            if t not in tasks.index:
                fail(EPISODES, f"episode {e['episode_index']}: unknown task {t!r}")
        if e["dataset_to_index"] - e["dataset_from_index"] != e["length"]:
            fail(EPISODES, f"episode {e['episode_index']}: range does not match its length")
    return episodes


def check_data(root: Path, info: dict, episodes: pd.DataFrame) -> int:
    """Checks every data file's column types and indices; returns the number of images read."""
    features = {k: f for k, f in info["features"].items() if f["dtype"] != "video"}
    chunks, files = episodes["data/chunk_index"], episodes["data/file_index"]
    pairs = sorted(set(zip(chunks, files, strict=True)))
    seen, images = 0, 0
    for chunk, file in pairs:
        rel = info["data_path"].format(chunk_index=chunk, file_index=file)
        table = pq.read_table(root / rel)
        for name, f in features.items():
            if name not in table.column_names:
                fail(rel, f"no column for feature {name}")
            if not arrow_type_ok(f, table.schema.field(name).type):
                fail(rel, f"{name}: {table.schema.field(name).type} does not store {f}")
        frame = table.column("frame_index").to_numpy()
        ep = table.column("episode_index").to_numpy()
        ts = table.column("timestamp").to_numpy()
        index = table.column("index").to_numpy()
        if not np.array_equal(index, np.arange(seen, seen + len(index))):
            fail(rel, "index is not the running frame number")
        seen += len(index)
        for e in np.unique(ep):
            rows = ep == e
            if not np.array_equal(frame[rows], np.arange(rows.sum())):
                fail(rel, f"episode {e}: frame_index is not 0..length-1")
            if not np.allclose(ts[rows], frame[rows] / info["fps"], atol=1e-4):
                fail(rel, f"episode {e}: timestamp is not frame_index / fps")
        for name, f in features.items():
            if f["dtype"] != "image":
                continue
            for cell in table.column(name).to_pylist()[:: max(1, table.num_rows // 8)]:
                img = np.asarray(Image.open(io.BytesIO(cell["bytes"])).convert("RGB"))
                if img.shape != tuple(f["shape"]):
                    fail(rel, f"{name}: image of shape {img.shape}, feature says {f['shape']}")
                images += 1
    if seen != info["total_frames"]:
        fail("data", f"{seen} frames, info says {info['total_frames']}")
    return images


def check_stats(root: Path, info: dict) -> list[str]:
    """Checks meta/stats.json's keys and shapes; returns the features it covers."""
    stats = json.loads((root / STATS).read_text())
    for name, s in stats.items():
        f = info["features"].get(name)
        if f is None:
            fail(STATS, f"statistics of unknown feature {name}")
        for key in STAT_KEYS:
            if key not in s:
                fail(STATS, f"{name}: no {key}")
        if np.asarray(s["count"]).shape != (1,):
            fail(STATS, f"{name}: count must have shape (1,)")
        want = (3, 1, 1) if f["dtype"] == "image" else None
        for key in ("min", "max", "mean", "std"):
            shape = np.asarray(s[key]).shape
            if want and shape != want:
                fail(STATS, f"{name}.{key}: shape {shape}, images need (3, 1, 1)")
            vector = f["dtype"] != "image" and len(f["shape"]) == 1
            if vector and shape not in ((f["shape"][0],), (1,)):
                fail(STATS, f"{name}.{key}: shape {shape} for feature shape {f['shape']}")
    return sorted(stats)


def try_lerobot(root: Path) -> str:
    """Loads the dataset with LeRobot's own class when the package is installed."""
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError:
        return "lerobot not installed; checked with pyarrow against its schema"
    ds = LeRobotDataset("local/skil-export", root=root)
    _ = ds[0]
    return f"LeRobotDataset loaded {ds.num_episodes} episodes"


def check(root: Path) -> dict:
    """All checks; the summary printed."""
    info = check_info(root)
    episodes = check_tables(root, info)
    images = check_data(root, info, episodes)
    stats = check_stats(root, info)
    return {
        "codebase_version": info["codebase_version"],
        "episodes": int(info["total_episodes"]),
        "frames": int(info["total_frames"]),
        "features": sorted(info["features"]),
        "stats": stats,
        "images_decoded": images,
        "reader": try_lerobot(root),
    }


def rewrite(src: Path, out: Path) -> None:
    """Writes SRC again as LeRobot's own writer would, without SKIL's extras."""
    info = json.loads((src / INFO).read_text())
    info.pop("skil", None)
    for name in ("observation.camera.intrinsics", "observation.camera.pose"):
        info["features"].pop(name, None)
    keep = list(info["features"])
    if out.exists():
        shutil.rmtree(out)
    (out / "meta").mkdir(parents=True)
    (out / INFO).write_text(json.dumps(info, indent=4))
    shutil.copy(src / STATS, out / STATS)
    tasks = pd.read_parquet(src / TASKS)
    tasks.to_parquet(out / TASKS)
    for f in sorted((src / EPISODES).rglob("*.parquet")):
        episodes = pd.read_parquet(f)
        episodes = episodes[[c for c in episodes.columns if not c.startswith("skil/")]]
        dest = out / f.relative_to(src)
        dest.parent.mkdir(parents=True, exist_ok=True)
        episodes.to_parquet(dest)
    for f in sorted((src / "data").rglob("*.parquet")):
        table = pq.read_table(f).select(keep)
        columns = {}
        for name in keep:
            col = table.column(name)
            t = col.type
            if info["features"][name]["dtype"] == "image":
                cells = []
                for cell in col.to_pylist():
                    buf = io.BytesIO()
                    Image.open(io.BytesIO(cell["bytes"])).save(buf, format="JPEG", quality=95)
                    cells.append({"bytes": buf.getvalue(), "path": None})
                columns[name] = pa.array(cells, type=col.type)
            elif pa.types.is_fixed_size_list(t):
                columns[name] = pa.array(col.to_pylist(), type=pa.list_(t.value_type))
            else:
                columns[name] = col
        dest = out / f.relative_to(src)
        dest.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.table(columns), dest)


def main() -> int:
    """Command line: ``check DIR`` or ``rewrite SRC OUT``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    c = sub.add_parser("check", help="check a LeRobot v3 dataset; print a JSON summary")
    c.add_argument("dir", type=Path)
    r = sub.add_parser("rewrite", help="write a dataset again as LeRobot's writer would")
    r.add_argument("src", type=Path)
    r.add_argument("out", type=Path)
    args = parser.parse_args()
    try:
        if args.command == "check":
            print(json.dumps(check(args.dir), indent=2))
        else:
            rewrite(args.src, args.out)
    except SchemaError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
