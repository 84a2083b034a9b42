"""The committed stubs are what generate_proto.py makes from proto/ today."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

PYTHON_DIR = Path(__file__).resolve().parents[1]
COMMITTED = PYTHON_DIR / "skil_bridge" / "_proto"


def _load_generator():
    spec = importlib.util.spec_from_file_location(
        "generate_proto", PYTHON_DIR / "generate_proto.py"
    )
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    sys.modules["generate_proto"] = module
    spec.loader.exec_module(module)
    return module


def _tree(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file() and "__pycache__" not in p.parts
    }


def test_committed_stubs_match_the_proto_files(tmp_path: Path) -> None:
    pytest.importorskip("grpc_tools", reason="grpcio-tools (extra 'test') regenerates the stubs")
    generator = _load_generator()
    generator.generate(tmp_path)
    fresh, committed = _tree(tmp_path), _tree(COMMITTED)
    assert sorted(fresh) == sorted(committed), "the set of generated files changed"
    stale = [name for name in fresh if fresh[name] != committed[name]]
    assert not stale, (
        f"stale generated stubs {stale}: run `python python/generate_proto.py` and commit"
    )


def test_stubs_import_inside_the_package() -> None:
    from skil_bridge._proto.skil.v1 import env_pb2, env_pb2_grpc, policy_pb2_grpc, types_pb2

    assert env_pb2.StepReply.DESCRIPTOR.full_name == "skil.v1.StepReply"
    assert types_pb2.Image.DESCRIPTOR.file.name == "skil/v1/types.proto"
    assert hasattr(env_pb2_grpc, "EnvServiceStub")
    assert hasattr(policy_pb2_grpc, "PolicyServiceServicer")
