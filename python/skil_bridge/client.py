"""``PolicyClient``: call a skil policy served by ``skil serve`` over ``PolicyService``.

>>> client = PolicyClient("127.0.0.1:50051")
>>> desc = client.describe()                       # obs/action horizons, dims, image size
>>> client.reset()
>>> chunk = client.act(state, rgb=rgb, depth=depth, intrinsics=(fx, fy, cx, cy),
...                    camera_to_base=(position, quaternion), time=t)
>>> chunk.actions                                   # (steps, dim) float32, oldest first

Inputs are checked against the served policy's description before anything is sent, and
every failure is a ``PolicyError`` (a gRPC status from the server: ``.code``, ``.details``) or a
``ValueError`` naming the argument (a bad input caught here).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass
from typing import Any

import grpc
import numpy as np
import numpy.typing as npt

from skil_bridge.geometry import PoseLike, pose_message
from skil_bridge.images import DEPTH_F32, DEPTH_U16, depth_image, label_image, rgb_image
from skil_bridge.proto import GRPC_OPTIONS, policy_pb2, policy_pb2_grpc, types_pb2

#: ``(fx, fy, cx, cy)``, a 3×3 camera matrix, a mapping with those keys or the message.
IntrinsicsLike = Any


class PolicyError(RuntimeError):
    """A PolicyService call failed.

    ``rpc`` names the call, ``code`` is the gRPC status (None when the reply itself was
    malformed) and ``details`` the server's message.
    """

    def __init__(self, rpc: str, code: grpc.StatusCode | None, details: str):
        self.rpc = rpc
        self.code = code
        self.details = details
        status = code.name if code is not None else "bad reply"
        super().__init__(f"PolicyService.{rpc} failed: {status}: {details}")


@dataclass
class Chunk:
    """One action chunk: ``actions`` (steps, dim) float32, oldest first, and its timing."""

    actions: np.ndarray
    #: The ``ActRequest.time`` this chunk answers, seconds.
    observation_time: float
    #: Seconds the server spent on perception (backbone and matching), then the policy.
    perception_seconds: float
    inference_seconds: float
    #: The chunk's number in the episode, from 0.
    index: int


@dataclass
class ActInput:
    """The arguments of one ``PolicyClient.act`` call, for ``act_stream``."""

    state: npt.ArrayLike
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    intrinsics: IntrinsicsLike = None
    camera_to_base: PoseLike | None = None
    segmentation: np.ndarray | None = None
    descriptors: np.ndarray | None = None
    time: float = 0.0
    camera: str = ""


def intrinsics_message(value: IntrinsicsLike, field: str = "intrinsics") -> types_pb2.Intrinsics:
    """An ``Intrinsics`` message from (fx, fy, cx, cy), a 3×3 matrix, a mapping or the message."""
    if isinstance(value, types_pb2.Intrinsics):
        fx, fy, cx, cy = value.fx, value.fy, value.cx, value.cy
    elif isinstance(value, Mapping):
        try:
            fx, fy, cx, cy = (float(value[k]) for k in ("fx", "fy", "cx", "cy"))
        except KeyError as error:
            raise ValueError(f"{field}: missing key {error}") from None
    else:
        a = np.asarray(value, dtype=np.float64)
        if a.shape == (3, 3):
            fx, fy, cx, cy = a[0, 0], a[1, 1], a[0, 2], a[1, 2]
        elif a.shape == (4,):
            fx, fy, cx, cy = a
        else:
            raise ValueError(
                f"{field}: expected (fx, fy, cx, cy) or a 3×3 camera matrix, got shape {a.shape}"
            )
    values = np.array([fx, fy, cx, cy], dtype=np.float64)
    if not np.all(np.isfinite(values)) or fx <= 0 or fy <= 0:
        raise ValueError(f"{field}: fx, fy, cx, cy = {values.tolist()} must be finite, fx, fy > 0")
    return types_pb2.Intrinsics(fx=float(fx), fy=float(fy), cx=float(cx), cy=float(cy))


class PolicyClient:
    """A client of ``PolicyService`` at ``address`` (``host:port``).

    ``timeout`` (seconds, None: none) bounds each unary call; ``act_stream`` has no deadline.
    The first ``act`` fetches the description (``describe``) to check inputs against it.
    """

    def __init__(self, address: str, timeout: float | None = 30.0):
        self.address = address
        self.timeout = timeout
        self._channel = grpc.insecure_channel(address, options=list(GRPC_OPTIONS))
        self._stub = policy_pb2_grpc.PolicyServiceStub(self._channel)
        #: The latest description (from ``describe`` or ``load``).
        self.description: policy_pb2.PolicyDescription | None = None

    def close(self) -> None:
        """Close the channel."""
        self._channel.close()

    def __enter__(self) -> PolicyClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def wait_ready(self, timeout: float = 30.0) -> None:
        """Block until the server accepts connections (PolicyError UNAVAILABLE after timeout)."""
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise PolicyError(
                "connect",
                grpc.StatusCode.UNAVAILABLE,
                f"no PolicyService at {self.address} within {timeout} s",
            ) from None

    def _unary(self, rpc: str, request: Any) -> Any:
        try:
            return getattr(self._stub, rpc)(request, timeout=self.timeout)
        except grpc.RpcError as error:
            raise PolicyError(rpc, error.code(), error.details() or "") from None

    def describe(self) -> policy_pb2.PolicyDescription:
        """What is being served (``PolicyDescription``: horizons, dims, image size, rate)."""
        self.description = self._unary("Describe", policy_pb2.PolicyDescribeRequest())
        return self.description

    def load(self, checkpoint: str, spec: str, reference: str = "") -> policy_pb2.PolicyDescription:
        """Load a checkpoint with its task spec (paths on the server's machine)."""
        self.description = self._unary(
            "Load", policy_pb2.LoadRequest(checkpoint=checkpoint, spec=spec, reference=reference)
        )
        return self.description

    def reset(self) -> None:
        """Start an episode: the server clears its observation window."""
        self._unary("Reset", policy_pb2.PolicyResetRequest())

    def request(self, item: ActInput | Mapping[str, Any]) -> policy_pb2.ActRequest:
        """The checked ``ActRequest`` of one observation (see ``act`` for the arguments)."""
        if isinstance(item, Mapping):
            item = ActInput(**item)
        desc = self.description or self.describe()
        return _act_request(desc, **asdict(item))

    def act(
        self,
        state: npt.ArrayLike,
        rgb: np.ndarray | None = None,
        depth: np.ndarray | None = None,
        intrinsics: IntrinsicsLike = None,
        camera_to_base: PoseLike | None = None,
        segmentation: np.ndarray | None = None,
        descriptors: np.ndarray | None = None,
        time: float = 0.0,
        camera: str = "",
    ) -> Chunk:
        """One observation in, the next action chunk out.

        ``state``: the robot state vector (``state_dim`` values: TCP position, orientation
        [qx, qy, qz, qw], gripper width, hand joints, as skil's ``RobotState::vector``).
        ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres or uint16 millimetres and
        optionally ``segmentation`` (H, W) ids, with ``intrinsics`` and ``camera_to_base``
        (OpenCV axes; (position, quaternion) or 4×4): the camera, needed when the policy reads
        descriptors and ``descriptors`` ((K, K + 3): K similarities, then the 3D position) are
        not given. ``time``: seconds since the episode started.
        """
        request = self.request(
            ActInput(
                state,
                rgb,
                depth,
                intrinsics,
                camera_to_base,
                segmentation,
                descriptors,
                time,
                camera,
            )
        )
        return self._chunk(self._unary("Act", request), "Act")

    def act_stream(self, inputs: Iterable[ActInput | Mapping[str, Any]]) -> Iterator[Chunk]:
        """``act`` over one stream: yields one chunk per input, in order.

        Each input is an ``ActInput`` or a mapping of ``act``'s keyword arguments. A bad input
        ends the stream and raises its ValueError here.
        """
        desc = self.description or self.describe()
        errors: list[Exception] = []

        def requests() -> Iterator[policy_pb2.ActRequest]:
            for item in inputs:
                try:
                    if isinstance(item, Mapping):
                        item = ActInput(**item)
                    request = _act_request(desc, **asdict(item))
                except Exception as error:  # re-raised in the caller's thread below
                    errors.append(error)
                    return
                yield request

        responses = self._stub.ActStream(requests())
        try:
            for reply in responses:
                yield self._chunk(reply, "ActStream")
        except grpc.RpcError as error:
            if errors:
                raise errors[0] from None
            raise PolicyError("ActStream", error.code(), error.details() or "") from None
        if errors:
            raise errors[0]

    def _chunk(self, reply: policy_pb2.ActionChunk, rpc: str) -> Chunk:
        if reply.steps * reply.dim != len(reply.actions):
            raise PolicyError(
                rpc,
                None,
                f"ActionChunk.actions has {len(reply.actions)} values, steps × dim is "
                f"{reply.steps} × {reply.dim}",
            )
        desc = self.description
        if desc is not None and desc.action_dim and reply.dim != desc.action_dim:
            raise PolicyError(
                rpc,
                None,
                f"ActionChunk.dim is {reply.dim}, PolicyDescription.action_dim is "
                f"{desc.action_dim}",
            )
        actions = np.asarray(reply.actions, dtype=np.float32).reshape(reply.steps, reply.dim)
        return Chunk(
            actions=actions,
            observation_time=reply.observation_time,
            perception_seconds=reply.perception_seconds,
            inference_seconds=reply.inference_seconds,
            index=reply.index,
        )


def _act_request(
    desc: policy_pb2.PolicyDescription,
    state: npt.ArrayLike,
    rgb: np.ndarray | None,
    depth: np.ndarray | None,
    intrinsics: IntrinsicsLike,
    camera_to_base: PoseLike | None,
    segmentation: np.ndarray | None,
    descriptors: np.ndarray | None,
    time: float,
    camera: str,
) -> policy_pb2.ActRequest:
    """Build and check an ActRequest against the description; ValueError names the argument."""
    s = np.asarray(state, dtype=np.float64).reshape(-1)
    if desc.state_dim and s.size != desc.state_dim:
        raise ValueError(f"state has {s.size} values, the policy's state_dim is {desc.state_dim}")
    if not np.all(np.isfinite(s)):
        raise ValueError(f"state[{int(np.flatnonzero(~np.isfinite(s))[0])}] is not finite")
    if not np.isfinite(time) or time < 0:
        raise ValueError(f"time is {time}: seconds since the episode started, finite and ≥ 0")
    request = policy_pb2.ActRequest(state=s.tolist(), time=float(time))

    if descriptors is not None:
        d = np.asarray(descriptors, dtype=np.float32)
        k = desc.keypoints or (d.shape[0] if d.ndim == 2 else 0)
        if d.shape != (k, k + 3):
            raise ValueError(
                f"descriptors has shape {d.shape}, the policy's {k} keypoints need ({k}, {k + 3})"
            )
        if not np.all(np.isfinite(d)):
            raise ValueError("descriptors has non-finite values")
        request.descriptors.keypoints = k
        request.descriptors.values.extend(d.ravel().tolist())

    camera_parts = {"depth": depth, "segmentation": segmentation}
    if rgb is None:
        given = [name for name, value in camera_parts.items() if value is not None]
        if given:
            raise ValueError(f"{', '.join(given)} given without rgb: a camera observation has rgb")
        if desc.reads_descriptors and descriptors is None:
            raise ValueError(
                "the policy reads keypoint descriptors: pass rgb, depth, intrinsics and "
                "camera_to_base, or descriptors"
            )
        return request

    if depth is None:
        raise ValueError("rgb given without depth: the camera observation needs metric depth")
    if intrinsics is None or camera_to_base is None:
        raise ValueError("a camera observation needs intrinsics and camera_to_base with it")
    cam = request.camera
    cam.camera = camera
    cam.rgb.CopyFrom(rgb_image(rgb, "rgb"))
    if (desc.image_width, desc.image_height) != (0, 0) and (cam.rgb.width, cam.rgb.height) != (
        desc.image_width,
        desc.image_height,
    ):
        raise ValueError(
            f"rgb is {cam.rgb.width}×{cam.rgb.height} (width×height), the policy was trained "
            f"on {desc.image_width}×{desc.image_height}"
        )
    d = np.asarray(depth)
    cam.depth.CopyFrom(depth_image(d, DEPTH_U16 if d.dtype == np.uint16 else DEPTH_F32, "depth"))
    if d.shape != (cam.rgb.height, cam.rgb.width):
        raise ValueError(f"depth has shape {d.shape}, rgb is {cam.rgb.height}×{cam.rgb.width}")
    if segmentation is not None:
        cam.segmentation.CopyFrom(label_image(segmentation, "segmentation"))
        if np.shape(segmentation) != (cam.rgb.height, cam.rgb.width):
            raise ValueError(
                f"segmentation has shape {np.shape(segmentation)}, rgb is "
                f"{cam.rgb.height}×{cam.rgb.width}"
            )
    request.intrinsics.CopyFrom(intrinsics_message(intrinsics))
    request.camera_to_base.CopyFrom(pose_message(camera_to_base, "camera_to_base"))
    return request
