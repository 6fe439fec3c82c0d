"""Marker perception (hgrail.robot.markers) on MuJoCo frames: ArUco markers drawn on the objects of the
hgrail MuJoCo tabletop (the UR5e and its gripper in view), a camera looking down at the table from
behind it at an angle, the camera-to-base transform calibrated from a marker on the table."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")  # before the first `import mujoco` (headless)
pytest.importorskip("mujoco")
cv2 = pytest.importorskip("cv2")

from hgrail.envs.mujoco_markers import BASE_AT, BASE_ID, BASE_SIZE, EYE, MarkerWorld  # noqa: E402
from hgrail.robot.markers import MarkerCamera, calibrate, detector, find_markers, square_centre  # noqa: E402


@pytest.fixture(scope="module")
def world():
    w = MarkerWorld()
    yield w
    w.close()


@pytest.fixture(scope="module")
def camera(world):
    found = find_markers(world.image(), detector("DICT_4X4_50"))
    base_cam, error = calibrate(found[BASE_ID], BASE_SIZE, BASE_AT, world.K, np.zeros(5))
    assert error < 0.5  # pixels
    heights = {n: world.height(n) for n in world.ids}
    return MarkerCamera(world.image, world.K, np.zeros(5), base_cam, world.ids, heights)


def test_calibration_finds_the_camera(camera):
    np.testing.assert_allclose(camera.base_cam[:3, 3], EYE, atol=0.02)  # 1.4 m away, from one 10 cm marker


def corners_and_centre(world) -> list[tuple[float, float]]:
    (x0, x1), (y0, y1) = world.scenario.workspace["x"], world.scenario.workspace["y"]
    m = 0.03  # the cylinder's radius from the edge
    return [(x0 + m, y0 + m), (x1 - m, y0 + m), (x0 + m, y1 - m), (x1 - m, y1 - m), ((x0 + x1) / 2, (y0 + y1) / 2)]


def test_cylinder_within_1_cm_at_the_workspace_corners_and_centre(world, camera):
    errors = []
    for x, y in corners_and_centre(world):
        world.put_cylinder("red_cylinder", x, y)
        seen = camera.objects()["red_cylinder"]
        assert seen is not None, (x, y)
        errors.append(math.dist(seen[:2], (x, y)))
    assert max(errors) <= 0.01, errors


def test_a_hidden_marker_is_absent_never_stale(world, camera):
    world.put_cylinder("red_cylinder", -0.20, 0.68)  # back in its holder: the holder's marker is under it
    seen = camera.objects()
    assert seen["holder"] is None and seen["red_cylinder"] is not None
    world.hide("square_box")
    assert camera.objects()["square_box"] is None  # seen a frame ago; not now
    world.hide(None)
    assert camera.objects()["square_box"] is not None


def test_square_centre_is_where_the_diagonals_cross():
    corners = np.array([[0.0, 0.0], [4.0, 0.0], [3.0, 2.0], [1.0, 2.0]])
    np.testing.assert_allclose(square_centre(corners), [2.0, 4.0 / 3.0])


def test_calibrate_command_then_the_robot_files_camera(world, tmp_path):
    """`hgrail robot calibrate --image` on a MuJoCo frame, then the env's camera from that robot file."""
    import subprocess
    import sys

    from hgrail.robot.markers import open_camera
    from hgrail.robot.robot_file import init_text, load_robot

    scenario = world.scenario
    (f, _, cx), (_, _, cy), _ = world.K
    text = init_text("10.0.0.2", scenario).replace("intrinsics = [900.0, 900.0, 640.0, 360.0]",
                                                   f"intrinsics = [{f}, {f}, {cx}, {cy}]")
    path = tmp_path / "robot.toml"
    path.write_text(text)
    world.put_cylinder("red_cylinder", 0.12, 0.52)  # off its holder: every marker in view
    cv2.imwrite(str(tmp_path / "frame.png"), world.image()[:, :, ::-1])
    cmd = [sys.executable, "-m", "hgrail.cli", "robot", "calibrate", "--robot", str(path), "--scenario",
           scenario.name, "--image", str(tmp_path / "frame.png")]
    out = subprocess.run(cmd, capture_output=True, text=True)
    assert out.returncode == 0 and "reprojection error" in out.stdout, out.stderr
    assert "markers not in view: none" in out.stdout
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "--overwrite" in again.stderr  # the calibration is not overwritten
    camera = open_camera(load_robot(path, scenario), grab=world.image)
    seen = camera.objects()["red_cylinder"]
    assert math.dist(seen[:2], (0.12, 0.52)) <= 0.01  # with the file's marker heights, not the exact ones
