from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class PixelFormat(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    PIXEL_FORMAT_UNSPECIFIED: _ClassVar[PixelFormat]
    PIXEL_FORMAT_RGB8: _ClassVar[PixelFormat]
    PIXEL_FORMAT_DEPTH_F32_METRES: _ClassVar[PixelFormat]
    PIXEL_FORMAT_DEPTH_U16_MILLIMETRES: _ClassVar[PixelFormat]
    PIXEL_FORMAT_LABEL_U16: _ClassVar[PixelFormat]

class Split(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    SPLIT_TRAIN: _ClassVar[Split]
    SPLIT_TEST: _ClassVar[Split]
PIXEL_FORMAT_UNSPECIFIED: PixelFormat
PIXEL_FORMAT_RGB8: PixelFormat
PIXEL_FORMAT_DEPTH_F32_METRES: PixelFormat
PIXEL_FORMAT_DEPTH_U16_MILLIMETRES: PixelFormat
PIXEL_FORMAT_LABEL_U16: PixelFormat
SPLIT_TRAIN: Split
SPLIT_TEST: Split

class Pose(_message.Message):
    __slots__ = ("position", "orientation")
    POSITION_FIELD_NUMBER: _ClassVar[int]
    ORIENTATION_FIELD_NUMBER: _ClassVar[int]
    position: _containers.RepeatedScalarFieldContainer[float]
    orientation: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, position: _Optional[_Iterable[float]] = ..., orientation: _Optional[_Iterable[float]] = ...) -> None: ...

class Image(_message.Message):
    __slots__ = ("width", "height", "format", "data")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    FORMAT_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    format: PixelFormat
    data: bytes
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., format: _Optional[_Union[PixelFormat, str]] = ..., data: _Optional[bytes] = ...) -> None: ...

class Intrinsics(_message.Message):
    __slots__ = ("fx", "fy", "cx", "cy")
    FX_FIELD_NUMBER: _ClassVar[int]
    FY_FIELD_NUMBER: _ClassVar[int]
    CX_FIELD_NUMBER: _ClassVar[int]
    CY_FIELD_NUMBER: _ClassVar[int]
    fx: float
    fy: float
    cx: float
    cy: float
    def __init__(self, fx: _Optional[float] = ..., fy: _Optional[float] = ..., cx: _Optional[float] = ..., cy: _Optional[float] = ...) -> None: ...

class SegmentLabel(_message.Message):
    __slots__ = ("object", "part")
    OBJECT_FIELD_NUMBER: _ClassVar[int]
    PART_FIELD_NUMBER: _ClassVar[int]
    object: str
    part: str
    def __init__(self, object: _Optional[str] = ..., part: _Optional[str] = ...) -> None: ...

class SegmentPose(_message.Message):
    __slots__ = ("id", "pose")
    ID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    id: int
    pose: Pose
    def __init__(self, id: _Optional[int] = ..., pose: _Optional[_Union[Pose, _Mapping]] = ...) -> None: ...

class CameraObservation(_message.Message):
    __slots__ = ("camera", "rgb", "depth", "segmentation", "segment_poses")
    CAMERA_FIELD_NUMBER: _ClassVar[int]
    RGB_FIELD_NUMBER: _ClassVar[int]
    DEPTH_FIELD_NUMBER: _ClassVar[int]
    SEGMENTATION_FIELD_NUMBER: _ClassVar[int]
    SEGMENT_POSES_FIELD_NUMBER: _ClassVar[int]
    camera: str
    rgb: Image
    depth: Image
    segmentation: Image
    segment_poses: _containers.RepeatedCompositeFieldContainer[SegmentPose]
    def __init__(self, camera: _Optional[str] = ..., rgb: _Optional[_Union[Image, _Mapping]] = ..., depth: _Optional[_Union[Image, _Mapping]] = ..., segmentation: _Optional[_Union[Image, _Mapping]] = ..., segment_poses: _Optional[_Iterable[_Union[SegmentPose, _Mapping]]] = ...) -> None: ...

class RobotObservation(_message.Message):
    __slots__ = ("joint_positions", "joint_velocities", "tcp_pose", "gripper_width", "state")
    JOINT_POSITIONS_FIELD_NUMBER: _ClassVar[int]
    JOINT_VELOCITIES_FIELD_NUMBER: _ClassVar[int]
    TCP_POSE_FIELD_NUMBER: _ClassVar[int]
    GRIPPER_WIDTH_FIELD_NUMBER: _ClassVar[int]
    STATE_FIELD_NUMBER: _ClassVar[int]
    joint_positions: _containers.RepeatedScalarFieldContainer[float]
    joint_velocities: _containers.RepeatedScalarFieldContainer[float]
    tcp_pose: Pose
    gripper_width: float
    state: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, joint_positions: _Optional[_Iterable[float]] = ..., joint_velocities: _Optional[_Iterable[float]] = ..., tcp_pose: _Optional[_Union[Pose, _Mapping]] = ..., gripper_width: _Optional[float] = ..., state: _Optional[_Iterable[float]] = ...) -> None: ...

class ObjectPose(_message.Message):
    __slots__ = ("name", "pose")
    NAME_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    name: str
    pose: Pose
    def __init__(self, name: _Optional[str] = ..., pose: _Optional[_Union[Pose, _Mapping]] = ...) -> None: ...

class Observation(_message.Message):
    __slots__ = ("cameras", "robot", "objects", "time")
    CAMERAS_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    OBJECTS_FIELD_NUMBER: _ClassVar[int]
    TIME_FIELD_NUMBER: _ClassVar[int]
    cameras: _containers.RepeatedCompositeFieldContainer[CameraObservation]
    robot: RobotObservation
    objects: _containers.RepeatedCompositeFieldContainer[ObjectPose]
    time: float
    def __init__(self, cameras: _Optional[_Iterable[_Union[CameraObservation, _Mapping]]] = ..., robot: _Optional[_Union[RobotObservation, _Mapping]] = ..., objects: _Optional[_Iterable[_Union[ObjectPose, _Mapping]]] = ..., time: _Optional[float] = ...) -> None: ...
