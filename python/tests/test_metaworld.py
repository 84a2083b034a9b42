"""The MetaWorld adapter: description, determinism, geometry of depth and segmentation, experts.

Skipped when metaworld or mujoco is not installed (``pip install -e 'python/[metaworld]'``).
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator

import numpy as np
import pytest

_MISSING = [name for name in ("metaworld", "mujoco") if importlib.util.find_spec(name) is None]
if _MISSING:
    pytest.skip(
        f"{' and '.join(_MISSING)} not installed (extra 'metaworld')", allow_module_level=True
    )

from conftest import ServerProcess, start_server  # noqa: E402

from skil_bridge import metaworld as mw  # noqa: E402  (selects MUJOCO_GL before mujoco loads)
from skil_bridge.geometry import matrix_from_quaternion, pose_matrix  # noqa: E402
from skil_bridge.images import depth_metres, image_array  # noqa: E402
from skil_bridge.proto import env_pb2, types_pb2  # noqa: E402
from skil_bridge.server import frame_message  # noqa: E402
from skil_bridge.validation import check_description, check_observation  # noqa: E402

SIZE = 96


@pytest.fixture(scope="module")
def button() -> Iterator[mw.MetaWorldServer]:
    """button-press-v3 in-process (rendered in the test thread)."""
    server = mw.MetaWorldServer("button-press-v3", size=SIZE)
    yield server
    server.close()


@pytest.fixture(scope="module")
def served() -> Iterator[ServerProcess]:
    """``python -m skil_bridge.metaworld --task button-press-v3`` in a subprocess."""
    server = start_server(["-m", "skil_bridge.metaworld", "--task", "button-press-v3"])
    yield server
    assert server.stop() == 0


def label_id(server: mw.MetaWorldServer, obj: str, part: str) -> int:
    labels = [(s.object, s.part) for s in server.description.segment_labels]
    return labels.index((obj, part)) + 1


def unproject(depth: np.ndarray, camera: env_pb2.CameraDescription) -> np.ndarray:
    """Base-frame points of every pixel (NaN where there is no depth)."""
    k = camera.intrinsics
    v, u = np.mgrid[0 : camera.height, 0 : camera.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
    to_base = pose_matrix(camera.camera_to_base)
    return (rays * depth[..., None]) @ to_base[:3, :3].T + to_base[:3, 3]


def project(point: np.ndarray, camera: env_pb2.CameraDescription) -> tuple[int, int]:
    """(column, row) of the pixel a base-frame point falls in."""
    to_base = pose_matrix(camera.camera_to_base)
    p = to_base[:3, :3].T @ (np.asarray(point) - to_base[:3, 3])
    k = camera.intrinsics
    return round(k.fx * p[0] / p[2] + k.cx), round(k.fy * p[1] / p[2] + k.cy)


def test_paper_task_names_and_policies_exist() -> None:
    tasks = mw.supported_tasks()
    for task in mw.PAPER_TASKS:
        assert task in tasks
    assert mw.metaworld.policies.ENV_POLICY_MAP["button-press-v3"].__name__ == (
        "SawyerButtonPressV3Policy"
    )


def test_description(button: mw.MetaWorldServer) -> None:
    d = button.description
    check_description(d)
    assert (d.task, d.control_hz, d.max_steps) == ("button-press-v3", 80.0, 500)
    assert (d.train_instances, d.test_instances, d.has_expert) == (50, 50, True)
    assert list(d.robot.joint_names) == list(mw.SAWYER_JOINTS)
    (cam,) = d.cameras
    assert (cam.name, cam.width, cam.height, cam.segmentation) == ("corner", SIZE, SIZE, True)
    f = (SIZE / 2) / np.tan(np.deg2rad(45.0) / 2)  # the corner camera's fovy is 45°
    k = cam.intrinsics
    assert (k.fx, k.fy, k.cx, k.cy) == pytest.approx((f, f, (SIZE - 1) / 2, (SIZE - 1) / 2))
    np.testing.assert_allclose(cam.camera_to_base.position, [-1.1, -0.4, 0.6])
    rot = matrix_from_quaternion(cam.camera_to_base.orientation)
    # Upright: the image's "down" points down in the world; the camera looks at the table.
    assert rot[2, 1] < 0
    assert rot[:, 2] @ np.array([1.1, 1.0, -0.6]) > 0.9 * np.linalg.norm([1.1, 1.0, -0.6])
    labels = [(s.object, s.part) for s in d.segment_labels]
    assert ("box", "button") in labels and ("box", "buttonbox") in labels
    assert ("tablelink", "tablelink") in labels and ("base", "hand") in labels
    assert list(d.object_names) == ["box"]


def test_observation_matches_the_description_and_the_simulator(
    button: mw.MetaWorldServer,
) -> None:
    button.reset(3, types_pb2.SPLIT_TRAIN, None, 0)
    frame = button.observe()
    obs = frame_message(frame, button.description.cameras, 0.0)
    check_observation(obs, button.description)
    data = button.data
    np.testing.assert_allclose(obs.robot.state[:3], data.body("hand").xpos)
    np.testing.assert_allclose(obs.robot.tcp_pose.position, data.body("hand").xpos)
    tcp = matrix_from_quaternion(obs.robot.tcp_pose.orientation)
    np.testing.assert_allclose(tcp[:, 2], [0, 0, -1], atol=0.05)  # the gripper points down
    assert 0.08 < obs.robot.gripper_width < 0.095  # open
    assert obs.robot.state[3] == pytest.approx(1.0)
    joint = data.joint("right_j3")
    assert obs.robot.joint_positions[3] == pytest.approx(joint.qpos[0])
    (box,) = obs.objects
    assert box.name == "box"
    np.testing.assert_allclose(box.pose.position, data.body("box").xpos)
    button_id = label_id(button, "box", "button")
    pose = next(p for p in obs.cameras[0].segment_poses if p.id == button_id)
    np.testing.assert_allclose(pose.pose.position, data.body("button").xpos)


def test_reset_is_deterministic_and_instances_differ(button: mw.MetaWorldServer) -> None:
    def observation(seed: int, split: int, instance: int | None) -> types_pb2.Observation:
        button.reset(seed, split, instance, 0)
        return frame_message(button.observe(), button.description.cameras, 0.0)

    first = observation(11, types_pb2.SPLIT_TRAIN, None)
    for _ in range(5):
        button.step(np.array([1, 0.5, 0, 1], dtype=np.float32), np.zeros(0))
    again = observation(11, types_pb2.SPLIT_TRAIN, None)
    assert first.SerializeToString() == again.SerializeToString()
    assert button.instance == int(np.random.default_rng(11).integers(50))

    def box_x(obs: types_pb2.Observation) -> float:
        return obs.objects[0].pose.position[0]

    train = {round(box_x(observation(0, types_pb2.SPLIT_TRAIN, i)), 6) for i in range(4)}
    test = {round(box_x(observation(0, types_pb2.SPLIT_TEST, i)), 6) for i in range(4)}
    assert len(train) == 4 and len(test) == 4 and not train & test
    assert box_x(observation(0, types_pb2.SPLIT_TEST, 52)) == box_x(
        observation(0, types_pb2.SPLIT_TEST, 2)
    )


def test_depth_of_the_table_plane_matches_its_geometry(button: mw.MetaWorldServer) -> None:
    button.reset(0, types_pb2.SPLIT_TRAIN, 0, 0)
    cam = button.description.cameras[0]
    frame = button.observe()
    depth, seg = frame.cameras[0].depth, frame.cameras[0].segmentation
    _, _, geoms = button.camera.render(button.data)
    # tablelink's box geom is the table top; its top face is the plane z = 0.
    model, data = button.model, button.data
    (top_geom,) = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] == model.body("tablelink").id
        and model.geom_type[g] == mw.mujoco.mjtGeom.mjGEOM_BOX
        and model.geom_group[g] in mw.VISIBLE_GROUPS
    ]
    top = data.geom_xpos[top_geom][2] + model.geom_size[top_geom][2]
    assert top == pytest.approx(0.0, abs=1e-9)
    board = geoms == top_geom
    assert board.sum() > 0.1 * board.size
    assert np.all(seg[board] == label_id(button, "tablelink", "tablelink"))
    # The ray-plane depth of every pixel, from the described intrinsics and pose.
    k = cam.intrinsics
    to_base = pose_matrix(cam.camera_to_base)
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
    dirs = rays @ to_base[:3, :3].T
    plane = (top - to_base[2, 3]) / dirs[..., 2]
    err = np.abs(depth - plane)[board]
    on_top = err < 0.001
    assert on_top.mean() > 0.7 and np.median(err) < 1e-4
    # The rest see the board's side faces: every pixel unprojects onto the box's surface.
    points = unproject(depth, cam)[board] - data.geom_xpos[top_geom]
    half = model.geom_size[top_geom]
    inside = np.all(np.abs(points) <= half + 0.002, axis=1)
    on_face = np.any(np.abs(np.abs(points) - half) < 0.002, axis=1)
    assert np.all(inside & on_face), points[~(inside & on_face)][:5]
    assert np.all(np.abs(points[on_top][:, 2] - half[2]) < 0.001)


def test_segmentation_of_the_button_sits_where_the_button_projects(
    button: mw.MetaWorldServer,
) -> None:
    button.reset(0, types_pb2.SPLIT_TRAIN, 0, 0)
    cam = button.description.cameras[0]
    frame = button.observe()
    seg, depth = frame.cameras[0].segmentation, frame.cameras[0].depth
    box_ids = {label_id(button, "box", "button"), label_id(button, "box", "buttonbox")}
    mask = np.isin(seg, list(box_ids))
    assert mask.sum() > 30
    # The button box's pixels unproject to points near the box body.
    points = unproject(depth, cam)[mask]
    box = button.data.body("buttonbox").xpos
    assert np.median(np.linalg.norm(points - box, axis=1)) < 0.15
    # The buttonbox body's origin projects into (or next to) its own segment.
    u, v = project(box, cam)
    window = seg[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3]
    assert np.isin(window, list(box_ids)).any()
    # No depth exactly where nothing was drawn.
    assert np.all((depth > 0) | (seg == 0))


def test_upright_is_the_mounted_image_turned_by_180_degrees(button: mw.MetaWorldServer) -> None:
    button.reset(0, types_pb2.SPLIT_TRAIN, 0, 0)
    raw = mw.MujocoCamera(button.model, button.data, "corner", SIZE, SIZE, upright=False)
    try:
        rgb_raw, depth_raw, geoms_raw = raw.render(button.data)
        rgb_up, depth_up, geoms_up = button.camera.render(button.data)
    finally:
        raw.close()
    assert button.camera.flipped and not raw.flipped
    np.testing.assert_array_equal(depth_up, depth_raw[::-1, ::-1])
    np.testing.assert_array_equal(geoms_up, geoms_raw[::-1, ::-1])
    assert np.mean(np.abs(rgb_up.astype(int) - rgb_raw[::-1, ::-1])) < 1.0
    np.testing.assert_allclose(raw.rotation @ np.diag([-1, -1, 1]), button.camera.rotation)


def test_invalid_situation(button: mw.MetaWorldServer) -> None:
    with pytest.raises(mw.InvalidArgument, match="situation = 2"):
        button.reset(0, 0, None, 2)


@pytest.mark.parametrize("task", mw.PAPER_TASKS)
def test_each_paper_task_serves_and_its_expert_succeeds(task: str) -> None:
    server = mw.MetaWorldServer(task, size=32)
    try:
        check_description(server.description)
        # Train instance 0: MetaWorld's box-close and soccer experts fail on a few placements.
        server.reset(1, types_pb2.SPLIT_TRAIN, 0, 0)
        check_observation(
            frame_message(server.observe(), server.description.cameras, 0.0), server.description
        )
        success = False
        for _ in range(server.description.max_steps):
            outcome = server.step(server.expert_action(), np.zeros(0))
            if outcome.success:
                success = True
                break
        assert success, f"{task}: the scripted expert did not succeed in 500 steps"
        labels = {(s.object, s.part) for s in server.description.segment_labels}
        for obj in server.description.object_names:
            assert any(o == obj for o, _ in labels)
    finally:
        server.close()


def test_task_objects_of_the_paper_tasks() -> None:
    expected = {
        "hammer-v3": ["hammerbody", "box"],
        "handle-pull-v3": ["box"],
        "soccer-v3": ["soccer_ball", "goal_whole"],
        "box-close-v3": ["boxbody", "boxbodytop"],
        "button-press-v3": ["box"],
        "window-open-v3": ["window"],
    }
    for task, objects in expected.items():
        env = mw.metaworld.env_dict.ALL_V3_ENVIRONMENTS[task]()  # the model is all it needs
        assert mw.task_objects(env.model) == objects, task
        env.close()


@pytest.mark.slow
def test_expert_succeeds_on_button_press_over_grpc(served: ServerProcess) -> None:
    stub = served.stub()
    desc = stub.Describe(env_pb2.DescribeRequest(), timeout=30)
    assert desc.task == "button-press-v3" and served.task == "button-press-v3"
    reply = stub.Reset(env_pb2.ResetRequest(seed=4, split=types_pb2.SPLIT_TEST), timeout=60)
    check_observation(reply.observation, desc)
    steps = 0
    while not reply.success and steps < desc.max_steps:
        action = stub.ExpertAction(env_pb2.ExpertActionRequest(), timeout=30).action
        reply = stub.Step(env_pb2.StepRequest(action=action), timeout=30)
        steps += 1
    assert reply.success, f"no success in {steps} steps"
    check_observation(reply.observation, desc)
    cam = reply.observation.cameras[0]
    assert image_array(cam.rgb).shape == (128, 128, 3)
    assert np.isfinite(depth_metres(cam.depth)).mean() > 0.5
