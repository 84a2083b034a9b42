from skil_bridge._proto.skil.v1 import types_pb2 as _types_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class ActionKind(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    ACTION_KIND_VECTOR: _ClassVar[ActionKind]
    ACTION_KIND_JOINT_POSITIONS: _ClassVar[ActionKind]
ACTION_KIND_VECTOR: ActionKind
ACTION_KIND_JOINT_POSITIONS: ActionKind

class DescribeRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class CameraDescription(_message.Message):
    __slots__ = ("name", "width", "height", "intrinsics", "camera_to_base", "depth_format", "segmentation")
    NAME_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    INTRINSICS_FIELD_NUMBER: _ClassVar[int]
    CAMERA_TO_BASE_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FORMAT_FIELD_NUMBER: _ClassVar[int]
    SEGMENTATION_FIELD_NUMBER: _ClassVar[int]
    name: str
    width: int
    height: int
    intrinsics: _types_pb2.Intrinsics
    camera_to_base: _types_pb2.Pose
    depth_format: _types_pb2.PixelFormat
    segmentation: bool
    def __init__(self, name: _Optional[str] = ..., width: _Optional[int] = ..., height: _Optional[int] = ..., intrinsics: _Optional[_Union[_types_pb2.Intrinsics, _Mapping]] = ..., camera_to_base: _Optional[_Union[_types_pb2.Pose, _Mapping]] = ..., depth_format: _Optional[_Union[_types_pb2.PixelFormat, str]] = ..., segmentation: _Optional[bool] = ...) -> None: ...

class RobotSpace(_message.Message):
    __slots__ = ("joint_names", "state_names")
    JOINT_NAMES_FIELD_NUMBER: _ClassVar[int]
    STATE_NAMES_FIELD_NUMBER: _ClassVar[int]
    joint_names: _containers.RepeatedScalarFieldContainer[str]
    state_names: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, joint_names: _Optional[_Iterable[str]] = ..., state_names: _Optional[_Iterable[str]] = ...) -> None: ...

class ActionSpace(_message.Message):
    __slots__ = ("kind", "dim", "low", "high", "names")
    KIND_FIELD_NUMBER: _ClassVar[int]
    DIM_FIELD_NUMBER: _ClassVar[int]
    LOW_FIELD_NUMBER: _ClassVar[int]
    HIGH_FIELD_NUMBER: _ClassVar[int]
    NAMES_FIELD_NUMBER: _ClassVar[int]
    kind: ActionKind
    dim: int
    low: _containers.RepeatedScalarFieldContainer[float]
    high: _containers.RepeatedScalarFieldContainer[float]
    names: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, kind: _Optional[_Union[ActionKind, str]] = ..., dim: _Optional[int] = ..., low: _Optional[_Iterable[float]] = ..., high: _Optional[_Iterable[float]] = ..., names: _Optional[_Iterable[str]] = ...) -> None: ...

class EnvDescription(_message.Message):
    __slots__ = ("protocol", "server", "task", "control_hz", "max_steps", "cameras", "segment_labels", "robot", "action_space", "train_instances", "test_instances", "has_expert", "object_names")
    PROTOCOL_FIELD_NUMBER: _ClassVar[int]
    SERVER_FIELD_NUMBER: _ClassVar[int]
    TASK_FIELD_NUMBER: _ClassVar[int]
    CONTROL_HZ_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    CAMERAS_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_LABELS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    ACTION_SPACE_FIELD_NUMBER: _ClassVar[int]
    TRAIN_INSTANCES_FIELD_NUMBER: _ClassVar[int]
    TEST_INSTANCES_FIELD_NUMBER: _ClassVar[int]
    HAS_EXPERT_FIELD_NUMBER: _ClassVar[int]
    OBJECT_NAMES_FIELD_NUMBER: _ClassVar[int]
    protocol: str
    server: str
    task: str
    control_hz: float
    max_steps: int
    cameras: _containers.RepeatedCompositeFieldContainer[CameraDescription]
    segment_labels: _containers.RepeatedCompositeFieldContainer[_types_pb2.SegmentLabel]
    robot: RobotSpace
    action_space: ActionSpace
    train_instances: int
    test_instances: int
    has_expert: bool
    object_names: _containers.RepeatedScalarFieldContainer[str]
    def __init__(self, protocol: _Optional[str] = ..., server: _Optional[str] = ..., task: _Optional[str] = ..., control_hz: _Optional[float] = ..., max_steps: _Optional[int] = ..., cameras: _Optional[_Iterable[_Union[CameraDescription, _Mapping]]] = ..., segment_labels: _Optional[_Iterable[_Union[_types_pb2.SegmentLabel, _Mapping]]] = ..., robot: _Optional[_Union[RobotSpace, _Mapping]] = ..., action_space: _Optional[_Union[ActionSpace, _Mapping]] = ..., train_instances: _Optional[int] = ..., test_instances: _Optional[int] = ..., has_expert: _Optional[bool] = ..., object_names: _Optional[_Iterable[str]] = ...) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("seed", "split", "instance", "situation")
    SEED_FIELD_NUMBER: _ClassVar[int]
    SPLIT_FIELD_NUMBER: _ClassVar[int]
    INSTANCE_FIELD_NUMBER: _ClassVar[int]
    SITUATION_FIELD_NUMBER: _ClassVar[int]
    seed: int
    split: _types_pb2.Split
    instance: int
    situation: int
    def __init__(self, seed: _Optional[int] = ..., split: _Optional[_Union[_types_pb2.Split, str]] = ..., instance: _Optional[int] = ..., situation: _Optional[int] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("action", "joint_targets")
    ACTION_FIELD_NUMBER: _ClassVar[int]
    JOINT_TARGETS_FIELD_NUMBER: _ClassVar[int]
    action: _containers.RepeatedScalarFieldContainer[float]
    joint_targets: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, action: _Optional[_Iterable[float]] = ..., joint_targets: _Optional[_Iterable[float]] = ...) -> None: ...

class StepReply(_message.Message):
    __slots__ = ("observation", "reward", "success", "terminated", "truncated", "message", "env_seconds")
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    SUCCESS_FIELD_NUMBER: _ClassVar[int]
    TERMINATED_FIELD_NUMBER: _ClassVar[int]
    TRUNCATED_FIELD_NUMBER: _ClassVar[int]
    MESSAGE_FIELD_NUMBER: _ClassVar[int]
    ENV_SECONDS_FIELD_NUMBER: _ClassVar[int]
    observation: _types_pb2.Observation
    reward: float
    success: bool
    terminated: bool
    truncated: bool
    message: str
    env_seconds: float
    def __init__(self, observation: _Optional[_Union[_types_pb2.Observation, _Mapping]] = ..., reward: _Optional[float] = ..., success: _Optional[bool] = ..., terminated: _Optional[bool] = ..., truncated: _Optional[bool] = ..., message: _Optional[str] = ..., env_seconds: _Optional[float] = ...) -> None: ...

class ExpertActionRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ExpertActionReply(_message.Message):
    __slots__ = ("action",)
    ACTION_FIELD_NUMBER: _ClassVar[int]
    action: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, action: _Optional[_Iterable[float]] = ...) -> None: ...
