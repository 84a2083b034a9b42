from skil_bridge._proto.skil.v1 import types_pb2 as _types_pb2
from google.protobuf.internal import containers as _containers
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class LoadRequest(_message.Message):
    __slots__ = ("checkpoint", "spec", "reference")
    CHECKPOINT_FIELD_NUMBER: _ClassVar[int]
    SPEC_FIELD_NUMBER: _ClassVar[int]
    REFERENCE_FIELD_NUMBER: _ClassVar[int]
    checkpoint: str
    spec: str
    reference: str
    def __init__(self, checkpoint: _Optional[str] = ..., spec: _Optional[str] = ..., reference: _Optional[str] = ...) -> None: ...

class PolicyDescribeRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class PolicyDescription(_message.Message):
    __slots__ = ("protocol", "policy", "task", "obs_horizon", "action_horizon", "action_dim", "state_dim", "reads_descriptors", "keypoints", "image_width", "image_height", "control_hz")
    PROTOCOL_FIELD_NUMBER: _ClassVar[int]
    POLICY_FIELD_NUMBER: _ClassVar[int]
    TASK_FIELD_NUMBER: _ClassVar[int]
    OBS_HORIZON_FIELD_NUMBER: _ClassVar[int]
    ACTION_HORIZON_FIELD_NUMBER: _ClassVar[int]
    ACTION_DIM_FIELD_NUMBER: _ClassVar[int]
    STATE_DIM_FIELD_NUMBER: _ClassVar[int]
    READS_DESCRIPTORS_FIELD_NUMBER: _ClassVar[int]
    KEYPOINTS_FIELD_NUMBER: _ClassVar[int]
    IMAGE_WIDTH_FIELD_NUMBER: _ClassVar[int]
    IMAGE_HEIGHT_FIELD_NUMBER: _ClassVar[int]
    CONTROL_HZ_FIELD_NUMBER: _ClassVar[int]
    protocol: str
    policy: str
    task: str
    obs_horizon: int
    action_horizon: int
    action_dim: int
    state_dim: int
    reads_descriptors: bool
    keypoints: int
    image_width: int
    image_height: int
    control_hz: float
    def __init__(self, protocol: _Optional[str] = ..., policy: _Optional[str] = ..., task: _Optional[str] = ..., obs_horizon: _Optional[int] = ..., action_horizon: _Optional[int] = ..., action_dim: _Optional[int] = ..., state_dim: _Optional[int] = ..., reads_descriptors: _Optional[bool] = ..., keypoints: _Optional[int] = ..., image_width: _Optional[int] = ..., image_height: _Optional[int] = ..., control_hz: _Optional[float] = ...) -> None: ...

class PolicyResetRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class PolicyResetReply(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class Descriptors(_message.Message):
    __slots__ = ("keypoints", "values")
    KEYPOINTS_FIELD_NUMBER: _ClassVar[int]
    VALUES_FIELD_NUMBER: _ClassVar[int]
    keypoints: int
    values: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, keypoints: _Optional[int] = ..., values: _Optional[_Iterable[float]] = ...) -> None: ...

class ActRequest(_message.Message):
    __slots__ = ("state", "camera", "intrinsics", "camera_to_base", "descriptors", "time")
    STATE_FIELD_NUMBER: _ClassVar[int]
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    INTRINSICS_FIELD_NUMBER: _ClassVar[int]
    CAMERA_TO_BASE_FIELD_NUMBER: _ClassVar[int]
    DESCRIPTORS_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    state: _containers.RepeatedScalarFieldContainer[float]
    camera: _types_pb2.CameraObservation
    intrinsics: _types_pb2.Intrinsics
    camera_to_base: _types_pb2.Pose
    descriptors: Descriptors
    time: float
    def __init__(self, state: _Optional[_Iterable[float]] = ..., camera: _Optional[_Union[_types_pb2.CameraObservation, _Mapping]] = ..., intrinsics: _Optional[_Union[_types_pb2.Intrinsics, _Mapping]] = ..., camera_to_base: _Optional[_Union[_types_pb2.Pose, _Mapping]] = ..., descriptors: _Optional[_Union[Descriptors, _Mapping]] = ..., time: _Optional[float] = ...) -> None: ...

class ActionChunk(_message.Message):
    __slots__ = ("actions", "steps", "dim", "observation_time", "perception_seconds", "inference_seconds", "index")
    ACTIONS_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    DIM_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_TIME_FIELD_NUMBER: _ClassVar[int]
    PERCEPTION_SECONDS_FIELD_NUMBER: _ClassVar[int]
    INFERENCE_SECONDS_FIELD_NUMBER: _ClassVar[int]
    INDEX_FIELD_NUMBER: _ClassVar[int]
    actions: _containers.RepeatedScalarFieldContainer[float]
    steps: int
    dim: int
    observation_time: float
    perception_seconds: float
    inference_seconds: float
    index: int
    def __init__(self, actions: _Optional[_Iterable[float]] = ..., steps: _Optional[int] = ..., dim: _Optional[int] = ..., observation_time: _Optional[float] = ..., perception_seconds: _Optional[float] = ..., inference_seconds: _Optional[float] = ..., index: _Optional[int] = ...) -> None: ...
