"""``EnvService`` around any gymnasium env: the base class, ``serve`` and the command-line pattern.

A subclass of ``EnvServer`` supplies what the protocol needs and gymnasium does not say:

- an ``EnvSpec`` (cameras with intrinsics and pose, robot layout, action space, rates, splits),
- ``observe()``: the current observation as a ``Frame`` of numpy arrays,
- optionally ``reset``/``step`` (the defaults call the gymnasium env and read ``info["success"]``)
  and ``expert_action``.

The server checks every ``StepRequest`` against the description (INVALID_ARGUMENT naming the
field), refuses ``Step`` before ``Reset`` and after the episode ended (FAILED_PRECONDITION), and
checks every observation its env produces (INTERNAL naming the field, so an env's bug shows up
at the server rather than as a confusing error in skil). One client, one episode at a time: all
env calls run on one worker thread.

Run one from the command line with ``add_server_arguments`` + ``run_server`` (see
``skil_bridge.envs.reach``): ``python -m MODULE --port N`` prints
``skil_bridge: serving TASK on HOST:PORT`` to stderr once it accepts connections and exits with
status 0 on SIGTERM or SIGINT.
"""

from __future__ import annotations

import abc
import argparse
import math
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from concurrent import futures
from dataclasses import dataclass, field
from typing import Any, TypeVar

import grpc
import numpy as np

from skil_bridge.geometry import PoseLike, pose_lists, pose_message
from skil_bridge.images import DEPTH_F32, ImageError, depth_image, label_image, rgb_image
from skil_bridge.proto import GRPC_OPTIONS, PROTOCOL, env_pb2, env_pb2_grpc, types_pb2
from skil_bridge.validation import (
    ProtocolError,
    check_action,
    check_description,
    check_joint_targets,
    check_observation,
)

ACTION_KIND_VECTOR = env_pb2.ACTION_KIND_VECTOR
ACTION_KIND_JOINT_POSITIONS = env_pb2.ACTION_KIND_JOINT_POSITIONS
SPLIT_TRAIN = types_pb2.SPLIT_TRAIN
SPLIT_TEST = types_pb2.SPLIT_TEST


class EnvError(Exception):
    """An error the server reports to the client with a gRPC status code."""

    code = grpc.StatusCode.INTERNAL


class InvalidArgument(EnvError):
    """The request is malformed or asks for something the env cannot do."""

    code = grpc.StatusCode.INVALID_ARGUMENT


class FailedPrecondition(EnvError):
    """The request is fine but the env is not in a state to answer it (e.g. Step before Reset)."""

    code = grpc.StatusCode.FAILED_PRECONDITION


class Unimplemented(EnvError):
    """The env does not offer this call (e.g. ExpertAction without an expert)."""

    code = grpc.StatusCode.UNIMPLEMENTED


@dataclass(frozen=True)
class CameraSpec:
    """A camera as it is mounted.

    ``intrinsics`` are (fx, fy, cx, cy) in pixels (OpenCV convention, top-left pixel's centre at
    (0, 0)); ``camera_to_base`` maps camera points (OpenCV axes: x right, y down, z forward) to
    robot-base points, as (position, quaternion [qx, qy, qz, qw]) or a 4×4 matrix.
    """

    name: str
    width: int
    height: int
    intrinsics: tuple[float, float, float, float]
    camera_to_base: PoseLike
    depth_format: int = DEPTH_F32
    segmentation: bool = False

    def message(self) -> env_pb2.CameraDescription:
        """The ``CameraDescription`` message."""
        fx, fy, cx, cy = (float(v) for v in self.intrinsics)
        return env_pb2.CameraDescription(
            name=self.name,
            width=self.width,
            height=self.height,
            intrinsics=types_pb2.Intrinsics(fx=fx, fy=fy, cx=cx, cy=cy),
            camera_to_base=pose_message(
                self.camera_to_base, f"camera {self.name!r} camera_to_base"
            ),
            depth_format=self.depth_format,
            segmentation=self.segmentation,
        )


@dataclass(frozen=True)
class EnvSpec:
    """What ``Describe`` answers (see ``proto/skil/v1/env.proto`` for each field)."""

    task: str
    server: str
    control_hz: float
    cameras: Sequence[CameraSpec]
    action_low: Sequence[float]
    action_high: Sequence[float]
    max_steps: int = 0
    action_kind: int = ACTION_KIND_VECTOR
    action_names: Sequence[str] = ()
    joint_names: Sequence[str] = ()
    state_names: Sequence[str] = ()
    #: (object, part) of segment ids 1, 2, ...
    segment_labels: Sequence[tuple[str, str]] = ()
    train_instances: int = 0
    test_instances: int = 0
    has_expert: bool = False
    object_names: Sequence[str] = ()

    def message(self) -> env_pb2.EnvDescription:
        """The ``EnvDescription`` message, checked for consistency (raises ProtocolError)."""
        if len(self.action_low) != len(self.action_high):
            raise ProtocolError(
                f"EnvSpec.action_low has {len(self.action_low)} values, action_high has "
                f"{len(self.action_high)}"
            )
        desc = env_pb2.EnvDescription(
            protocol=PROTOCOL,
            server=self.server,
            task=self.task,
            control_hz=float(self.control_hz),
            max_steps=int(self.max_steps),
            cameras=[camera.message() for camera in self.cameras],
            segment_labels=[
                types_pb2.SegmentLabel(object=obj, part=part) for obj, part in self.segment_labels
            ],
            robot=env_pb2.RobotSpace(
                joint_names=list(self.joint_names), state_names=list(self.state_names)
            ),
            action_space=env_pb2.ActionSpace(
                kind=self.action_kind,
                dim=len(self.action_low),
                low=[float(v) for v in self.action_low],
                high=[float(v) for v in self.action_high],
                names=list(self.action_names),
            ),
            train_instances=int(self.train_instances),
            test_instances=int(self.test_instances),
            has_expert=self.has_expert,
            object_names=list(self.object_names),
        )
        check_description(desc)
        return desc


@dataclass
class CameraFrame:
    """One camera's images and the poses of its labelled segments' bodies.

    ``rgb`` is (H, W, 3) uint8; ``depth`` (H, W) float32 metres (or uint16 millimetres for a
    DEPTH_U16 camera); ``segmentation`` (H, W) integer segment ids; ``segment_poses`` maps
    segment ids to their bodies' poses in the base frame.
    """

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray | None = None
    segment_poses: Mapping[int, PoseLike] = field(default_factory=dict)


@dataclass
class Frame:
    """Everything the env reports at one instant, as numpy arrays and plain numbers.

    ``cameras`` are in ``EnvSpec.cameras`` order. ``time`` defaults to steps since the reset
    divided by ``control_hz``.
    """

    cameras: Sequence[CameraFrame]
    joint_positions: Sequence[float] = ()
    joint_velocities: Sequence[float] = ()
    tcp_pose: PoseLike | None = None
    gripper_width: float | None = None
    state: Sequence[float] = ()
    objects: Mapping[str, PoseLike] = field(default_factory=dict)
    time: float | None = None


@dataclass
class StepOutcome:
    """What followed a step, apart from the observation."""

    reward: float = 0.0
    success: bool = False
    terminated: bool = False
    truncated: bool = False
    message: str = ""


def frame_message(
    frame: Frame,
    cameras: Sequence[env_pb2.CameraDescription],
    time: float,
    out: types_pb2.Observation | None = None,
) -> types_pb2.Observation:
    """The ``Observation`` message of a frame.

    Written into ``out`` when given (an empty message, e.g. ``StepReply.observation``: that
    saves copying the images once more). Images are converted with the dtype checks of
    ``skil_bridge.images``; errors (ImageError, ValueError) name the field.
    """
    if len(frame.cameras) != len(cameras):
        raise ProtocolError(
            f"Frame.cameras has {len(frame.cameras)} entries, the spec has {len(cameras)} cameras"
        )
    obs = types_pb2.Observation() if out is None else out
    obs.time = time if frame.time is None else float(frame.time)
    for i, (cam, desc) in enumerate(zip(frame.cameras, cameras, strict=True)):
        f = f"Observation.cameras[{i}]"
        msg = obs.cameras.add(camera=desc.name)
        msg.rgb.CopyFrom(rgb_image(cam.rgb, f"{f}.rgb"))
        msg.depth.CopyFrom(depth_image(cam.depth, desc.depth_format, f"{f}.depth"))
        if cam.segmentation is not None:
            msg.segmentation.CopyFrom(label_image(cam.segmentation, f"{f}.segmentation"))
        ids = sorted(cam.segment_poses)
        poses = pose_lists(
            [cam.segment_poses[i] for i in ids],
            lambda k, f=f, ids=ids: f"{f}.segment_poses[id {ids[k]}]",
        )
        # Dozens of poses per frame: a dict initialiser is the cheapest way into upb here.
        add = msg.segment_poses.add
        for seg_id, (position, orientation) in zip(ids, poses, strict=True):
            add(id=int(seg_id), pose={"position": position, "orientation": orientation})
    robot = obs.robot
    robot.joint_positions.extend(float(v) for v in frame.joint_positions)
    robot.joint_velocities.extend(float(v) for v in frame.joint_velocities)
    robot.state.extend(float(v) for v in frame.state)
    if frame.tcp_pose is not None:
        robot.tcp_pose.CopyFrom(pose_message(frame.tcp_pose, "Observation.robot.tcp_pose"))
    if frame.gripper_width is not None:
        robot.gripper_width = float(frame.gripper_width)
    for name, pose in frame.objects.items():
        obs.objects.add(name=name, pose=pose_message(pose, f"Observation.objects[{name!r}]"))
    return obs


#: Which outgoing observations ``EnvServer`` checks: every one, the first of each episode, none.
CHECK_MODES = ("all", "reset", "none")


class EnvServer(abc.ABC):
    """Serves one env over ``EnvService``; subclass it and pass an instance to ``serve``.

    ``env`` is the wrapped gymnasium env (None when the subclass drives something else). The
    defaults of ``reset`` and ``step`` call it and keep its latest ``(obs, info)`` in
    ``last_obs`` / ``last_info`` for ``observe``. ``steps`` counts the steps since the reset.
    ``check_observations`` says which outgoing observations are checked against the
    description before they are sent: ``"reset"`` (the default) the first of each episode, which
    catches a wrong camera, image size, format or vector length where it starts; ``"all"`` every
    one (about 0.5 ms for a 128² RGB-D + segmentation frame); ``"none"`` none. The client checks
    every observation on arrival in any case (skil does).
    """

    def __init__(self, spec: EnvSpec, env: Any = None, *, check_observations: str = "reset"):
        if check_observations not in CHECK_MODES:
            raise ValueError(
                f"check_observations = {check_observations!r}: one of {', '.join(CHECK_MODES)}"
            )
        self.spec = spec
        self.env = env
        self.check_observations = check_observations
        self.description = spec.message()
        self.last_obs: Any = None
        self.last_info: dict[str, Any] = {}
        self.steps = 0

    @abc.abstractmethod
    def observe(self) -> Frame:
        """The observation of the env's current state (after ``reset`` or ``step``)."""

    def reset(self, seed: int, split: int, instance: int | None, situation: int) -> None:
        """Start an episode.

        ``split`` is SPLIT_TRAIN or SPLIT_TEST; ``instance`` indexes the split's instances
        (None: draw it from the seed); ``situation`` is the paper's scene variation (0 none).
        The default refuses situations other than 0 and calls ``env.reset(seed=seed,
        options={"split": ..., "instance": ...})``.
        """
        if situation != 0:
            raise InvalidArgument(
                f"ResetRequest.situation = {situation}: this env cannot change its scene "
                "(only situation 0)"
            )
        self.last_obs, self.last_info = self.env.reset(
            seed=seed, options={"split": split, "instance": instance}
        )

    def step(self, action: np.ndarray, joint_targets: np.ndarray) -> StepOutcome:
        """Execute one checked action.

        The default steps the gymnasium env and reads ``info["success"]``.
        """
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.last_obs, self.last_info = obs, info
        return StepOutcome(
            reward=float(reward),
            success=bool(info.get("success", False)),
            terminated=bool(terminated),
            truncated=bool(truncated),
        )

    def expert_action(self) -> np.ndarray:
        """The scripted expert's action for the current state (override with ``has_expert``)."""
        raise Unimplemented(f"{self.spec.task}: this env has no scripted expert")

    def close(self) -> None:
        """Release the env's resources; called on the worker thread when the server stops."""
        if self.env is not None and hasattr(self.env, "close"):
            self.env.close()


@dataclass
class Faults:
    """Fault injection for the client's fault tests.

    Steps are counted over the process life: every Step request that arrives, valid or not,
    from 1.
    """

    #: ``os._exit(3)`` when this Step arrives.
    die_at_step: int | None = None
    #: Never answer this Step (until the server is stopped).
    hang_at_step: int | None = None
    #: Reply to this Step with a broken observation of kind ``bad_kind``.
    bad_observation_at_step: int | None = None
    #: ``nan-state``: a NaN in robot.state; ``wrong-image-size``: the first camera's RGB image
    #: one row short (63×64 rows×columns for a 64×64 camera).
    bad_kind: str = "nan-state"


BAD_KINDS = ("nan-state", "wrong-image-size")

_R = TypeVar("_R")


def _corrupt(obs: types_pb2.Observation, kind: str) -> None:
    if kind == "nan-state":
        if obs.robot.state:
            obs.robot.state[0] = math.nan
        else:
            obs.robot.state.append(math.nan)
    elif kind == "wrong-image-size":
        rgb = obs.cameras[0].rgb
        rgb.data = rgb.data[: (rgb.height - 1) * rgb.width * 3]
        rgb.height -= 1
    else:
        raise ValueError(f"unknown bad observation kind {kind!r}; one of {BAD_KINDS}")


class _Servicer(env_pb2_grpc.EnvServiceServicer):
    """The gRPC face of an EnvServer: request checks, episode state, errors, faults."""

    def __init__(self, env: EnvServer, faults: Faults, stopping: threading.Event):
        self._env = env
        self._desc = env.description
        self._faults = faults
        self._stopping = stopping
        self._lock = threading.Lock()
        self._step_requests = 0
        self._episode = False
        self._ended = ""

    def _call(self, context: grpc.ServicerContext, rpc: str, fn: Callable[[], _R]) -> _R:
        """Run ``fn`` under the lock; turn exceptions into status codes named after ``rpc``."""
        try:
            with self._lock:
                return fn()
        except EnvError as error:
            code, text = error.code, str(error)
        except (ProtocolError, ImageError) as error:
            # Requests are checked into InvalidArgument; these come from the env's own
            # observation: the server's fault, not the client's.
            code, text = grpc.StatusCode.INTERNAL, f"the env's observation is invalid: {error}"
        except Exception as error:
            traceback.print_exc(file=sys.stderr)
            code, text = grpc.StatusCode.INTERNAL, f"{rpc}: {type(error).__name__}: {error}"
        if code == grpc.StatusCode.INTERNAL:
            # The env's state is unknown after its own failure.
            self._episode = False
            self._ended = f"the env failed in {rpc}; call Reset"
        context.abort(code, text)
        raise AssertionError("unreachable: context.abort raises")

    def _reply(self, outcome: StepOutcome, started: float, *, first: bool) -> env_pb2.StepReply:
        """The reply to a call that began at ``started`` (``time.perf_counter()``).

        ``first``: the reply to a reset, which carries the episode's first observation.
        """
        frame = self._env.observe()
        env_seconds = time.perf_counter() - started
        reply = env_pb2.StepReply(
            reward=outcome.reward,
            success=outcome.success,
            terminated=outcome.terminated,
            truncated=outcome.truncated,
            message=outcome.message,
            env_seconds=env_seconds,
        )
        obs = frame_message(
            frame,
            self._desc.cameras,
            self._env.steps / self._desc.control_hz,
            out=reply.observation,
        )
        mode = self._env.check_observations
        if mode == "all" or (mode == "reset" and first):
            check_observation(obs, self._desc)
        return reply

    def Describe(self, request: env_pb2.DescribeRequest, context: grpc.ServicerContext):  # noqa: N802
        """EnvService.Describe."""
        return self._desc

    def Reset(self, request: env_pb2.ResetRequest, context: grpc.ServicerContext):  # noqa: N802
        """EnvService.Reset."""

        def run() -> env_pb2.StepReply:
            if request.split not in (SPLIT_TRAIN, SPLIT_TEST):
                raise InvalidArgument(
                    f"ResetRequest.split = {request.split} is not a Split (SPLIT_TRAIN = 0, "
                    "SPLIT_TEST = 1)"
                )
            instance = request.instance if request.HasField("instance") else None
            started = time.perf_counter()
            # A refused reset (InvalidArgument) leaves the episode as it was.
            self._env.reset(request.seed, request.split, instance, request.situation)
            self._episode = False
            self._env.steps = 0
            reply = self._reply(StepOutcome(), started, first=True)
            self._episode, self._ended = True, ""
            return reply

        return self._call(context, "Reset", run)

    def Step(self, request: env_pb2.StepRequest, context: grpc.ServicerContext):  # noqa: N802
        """EnvService.Step."""
        with self._lock:
            self._step_requests += 1
            n = self._step_requests
        faults = self._faults
        if faults.die_at_step == n:
            print(f"skil_bridge: --die-at-step {n}: exiting with status 3", file=sys.stderr)
            sys.stderr.flush()
            os._exit(3)
        if faults.hang_at_step == n:
            print(f"skil_bridge: --hang-at-step {n}: not answering", file=sys.stderr, flush=True)
            self._stopping.wait()
            context.abort(grpc.StatusCode.UNAVAILABLE, "the server is shutting down")

        def run() -> env_pb2.StepReply:
            try:
                action = check_action(request.action, self._desc.action_space, "StepRequest.action")
                check_joint_targets(
                    request.joint_targets,
                    self._desc.robot.joint_names,
                    "StepRequest.joint_targets",
                )
            except ProtocolError as error:
                raise InvalidArgument(str(error)) from None
            if not self._episode:
                raise FailedPrecondition(
                    f"Step without an episode: {self._ended or 'call Reset first'}"
                )
            started = time.perf_counter()
            outcome = self._env.step(action, np.asarray(request.joint_targets, dtype=np.float64))
            self._env.steps += 1
            reply = self._reply(outcome, started, first=False)
            if outcome.terminated or outcome.truncated:
                how = "terminated" if outcome.terminated else "truncated"
                self._episode = False
                self._ended = f"the episode ended ({how}) at step {self._env.steps}; call Reset"
            if faults.bad_observation_at_step == n:
                print(
                    f"skil_bridge: --bad-observation-at-step {n}: sending {faults.bad_kind}",
                    file=sys.stderr,
                    flush=True,
                )
                _corrupt(reply.observation, faults.bad_kind)
            return reply

        return self._call(context, "Step", run)

    def ExpertAction(  # noqa: N802
        self, request: env_pb2.ExpertActionRequest, context: grpc.ServicerContext
    ):
        """EnvService.ExpertAction."""

        def run() -> env_pb2.ExpertActionReply:
            if not self._desc.has_expert:
                raise Unimplemented(f"{self._desc.task}: this env has no scripted expert")
            if not self._episode:
                raise FailedPrecondition(
                    f"ExpertAction without an episode: {self._ended or 'call Reset first'}"
                )
            space = self._desc.action_space
            action = np.asarray(self._env.expert_action(), dtype=np.float32).reshape(-1)
            # The expert is the env's: a wrong action is the server's fault.
            try:
                action = check_action(action, space, "ExpertActionReply.action")
            except ProtocolError as error:
                raise EnvError(f"the env's expert is wrong: {error}") from None
            return env_pb2.ExpertActionReply(action=action.tolist())

        return self._call(context, "ExpertAction", run)


def _address(host: str, port: int) -> str:
    return f"[{host}]:{port}" if ":" in host and not host.startswith("[") else f"{host}:{port}"


class ServerHandle:
    """A running EnvService server: ``port``, ``address``, ``stop()``, ``wait()``."""

    def __init__(
        self,
        server: grpc.Server,
        executor: futures.ThreadPoolExecutor,
        env: EnvServer,
        host: str,
        port: int,
        stopping: threading.Event,
    ):
        self._server = server
        self._executor = executor
        self._env = env
        self._stopping = stopping
        self._stopped = False
        self.host = host
        self.port = port
        self.address = _address(host, port)

    def stop(self, grace: float = 1.0) -> None:
        """Stop serving (in-flight calls get ``grace`` seconds) and close the env."""
        if self._stopped:
            return
        self._stopped = True
        self._stopping.set()  # releases a --hang-at-step handler
        self._server.stop(grace).wait()
        # The env's resources (e.g. an OpenGL context) belong to the worker thread.
        try:
            self._executor.submit(self._env.close).result(timeout=10)
        finally:
            self._executor.shutdown(wait=False)

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the server terminates (True) or ``timeout`` passes (False)."""
        return self._server.wait_for_termination(timeout)

    def __enter__(self) -> ServerHandle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def serve(
    env_server: EnvServer, port: int, host: str = "127.0.0.1", *, faults: Faults | None = None
) -> ServerHandle:
    """Start serving ``env_server`` on ``host:port`` and return at once.

    Port 0 picks a free port (see ``ServerHandle.port``). One worker thread runs every call.
    """
    stopping = threading.Event()
    executor = futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="skil-env")
    server = grpc.server(executor, options=list(GRPC_OPTIONS))
    env_pb2_grpc.add_EnvServiceServicer_to_server(
        _Servicer(env_server, faults or Faults(), stopping), server
    )
    address = _address(host, port)
    try:
        bound = server.add_insecure_port(address)
    except RuntimeError as error:  # newer grpcio raises instead of returning 0
        raise OSError(f"cannot listen on {address}: {error}") from None
    if bound == 0:
        raise OSError(f"cannot listen on {address}")
    server.start()
    return ServerHandle(server, executor, env_server, host, bound, stopping)


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value}: steps count from 1")
    return value


def add_server_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the server flags to a command-line parser.

    They are ``--port``, ``--host``, ``--check-observations`` and the fault-injection flags.
    """
    parser.add_argument("--port", type=int, required=True, help="port to listen on (0: any)")
    parser.add_argument("--host", default="127.0.0.1", help="address to listen on")
    parser.add_argument(
        "--check-observations",
        choices=CHECK_MODES,
        help="which outgoing observations to check against the description: all, the first of "
        "each episode (reset), or none. Default: the env server's own setting (reset)",
    )
    faults = parser.add_argument_group(
        "fault injection (for the client's fault tests; Step requests are counted over the "
        "whole process life, from 1)"
    )
    faults.add_argument(
        "--die-at-step",
        type=_positive,
        metavar="K",
        help="exit at once with status 3 (os._exit) when the K-th Step arrives",
    )
    faults.add_argument(
        "--hang-at-step",
        type=_positive,
        metavar="K",
        help="never answer the K-th Step (the process still exits on SIGTERM)",
    )
    faults.add_argument(
        "--bad-observation-at-step",
        type=_positive,
        metavar="K",
        help="answer the K-th Step with a broken observation (see --bad-kind)",
    )
    faults.add_argument(
        "--bad-kind",
        choices=BAD_KINDS,
        default="nan-state",
        help="nan-state: robot.state[0] is NaN; wrong-image-size: the first camera's RGB "
        "image is one row short (63×64 for a 64×64 camera). Default: %(default)s",
    )


def faults_from_args(args: argparse.Namespace) -> Faults:
    """The Faults the parsed flags ask for."""
    return Faults(
        die_at_step=args.die_at_step,
        hang_at_step=args.hang_at_step,
        bad_observation_at_step=args.bad_observation_at_step,
        bad_kind=args.bad_kind,
    )


def _stop_on_signals() -> threading.Event:
    """An event set by SIGTERM or SIGINT (installed in the main thread)."""
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, on_signal)
    return stop


def run_server(
    env_server: EnvServer, args: argparse.Namespace, stop: threading.Event | None = None
) -> int:
    """Serve until SIGTERM or SIGINT (or until ``stop`` is set) and return the exit status.

    Prints the ready line to stderr once the server accepts connections.
    """
    stop = stop or _stop_on_signals()
    if stop.is_set():  # a signal arrived while the env was being built
        env_server.close()
        return 0
    if getattr(args, "check_observations", None) is not None:
        env_server.check_observations = args.check_observations
    try:
        handle = serve(env_server, args.port, args.host, faults=faults_from_args(args))
    except OSError as error:
        print(f"skil_bridge: {error}", file=sys.stderr)
        return 1
    print(
        f"skil_bridge: serving {env_server.spec.task} on {handle.address}",
        file=sys.stderr,
        flush=True,
    )
    while not stop.wait(0.5):
        pass
    handle.stop(grace=0.5)
    return 0


def cli(
    build: Callable[[argparse.Namespace], EnvServer],
    parser: argparse.ArgumentParser,
    argv: Sequence[str] | None = None,
) -> int:
    """Run the ``python -m MODULE --port N`` pattern.

    Adds the server flags to ``parser``, parses, ``build``s the EnvServer from the arguments and
    serves it until SIGTERM/SIGINT.
    """
    add_server_arguments(parser)
    args = parser.parse_args(argv)
    # Before building: a SIGTERM while a slow env loads still ends the process with status 0.
    stop = _stop_on_signals()
    return run_server(build(args), args, stop)


__all__ = [
    "ACTION_KIND_JOINT_POSITIONS",
    "ACTION_KIND_VECTOR",
    "BAD_KINDS",
    "CHECK_MODES",
    "SPLIT_TEST",
    "SPLIT_TRAIN",
    "CameraFrame",
    "CameraSpec",
    "EnvError",
    "EnvServer",
    "EnvSpec",
    "FailedPrecondition",
    "Faults",
    "Frame",
    "InvalidArgument",
    "ServerHandle",
    "StepOutcome",
    "Unimplemented",
    "add_server_arguments",
    "cli",
    "faults_from_args",
    "frame_message",
    "run_server",
    "serve",
]
