"""Object positions from a camera and ArUco markers (OpenCV's ``cv2.aruco``, the robot extra).

Each object carries a square marker on its top, at a height the robot file gives; one more marker lies
flat on the table at a measured position of the robot base frame, its printed top edge facing +y (away
from the robot), its left edge facing -x. Calibration (:func:`calibrate`) is the pose of that base
marker in the camera (``solvePnP``, IPPE for a square: Collins and Bartoli, "Infinitesimal Plane-based
Pose Estimation", IJCV 2014), inverted: the camera's pose in the base frame.

An object's position is where the ray through its marker's centre meets the plane of its marker's
height. This needs only the centre pixel, which a detector finds to a fraction of a pixel; the marker's
own pose estimate (its depth, from a 4 cm square seen by a few dozen pixels) would be centimetres off.
The centre of the square in the image is the intersection of the diagonals of its corners (a
perspective image of a square's centre; the mean of the corners is not). A marker not found in this
frame gives None: positions are never carried over from an earlier frame.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["MarkerCamera", "calibrate", "calibrate_robot", "camera_matrix", "detector", "find_markers", "locate",
           "open_camera", "square_centre", "video_source"]


def _cv2() -> Any:
    try:
        import cv2
    except ImportError:
        raise ImportError("marker perception needs OpenCV: pip install 'hgrail[robot]'") from None
    return cv2


def detector(dictionary: str) -> Any:
    """An ArUco detector for a predefined dictionary (e.g. ``DICT_4X4_50``), corners refined to sub-pixel."""
    cv2 = _cv2()
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params)


def find_markers(image: NDArray[np.uint8], aruco: Any) -> dict[int, NDArray[np.float64]]:
    """Marker id -> its four image corners (top-left, top-right, bottom-right, bottom-left as printed)."""
    cv2 = _cv2()
    grey = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    corners, ids, _ = aruco.detectMarkers(grey)
    if ids is None:
        return {}
    return {int(i): c.reshape(4, 2).astype(np.float64) for i, c in zip(ids.ravel(), corners)}


def _square(size: float) -> NDArray[np.float64]:
    """A marker's corners in its own frame (x right, y up as printed, z out of the paper)."""
    h = size / 2
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)


def calibrate(corners: NDArray[np.float64], size: float, position: tuple[float, float, float],
              K: NDArray[np.float64], dist: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """The camera's pose in the base frame (4x4) from the base marker's corners; and the RMS reprojection
    error in pixels (a few tenths for a good calibration)."""
    cv2 = _cv2()
    ok, rvec, tvec = cv2.solvePnP(_square(size), corners, K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if not ok:
        raise ValueError("solvePnP found no pose for the base marker")
    projected, _ = cv2.projectPoints(_square(size), rvec, tvec, K, dist)
    error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - corners) ** 2, axis=1))))
    cam_marker = np.eye(4)
    cam_marker[:3, :3], cam_marker[:3, 3] = cv2.Rodrigues(rvec)[0], tvec.ravel()
    base_marker = np.eye(4)
    base_marker[:3, 3] = position  # lying flat, its axes along the base's
    return base_marker @ np.linalg.inv(cam_marker), error


def square_centre(corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """The image of a square's centre: where its diagonals cross."""
    p0, p1, p2, p3 = corners
    d1, d2 = p2 - p0, p3 - p1
    t = np.linalg.solve(np.column_stack([d1, -d2]), p1 - p0)[0]
    return p0 + t * d1


def locate(corners: NDArray[np.float64], height: float, base_cam: NDArray[np.float64], K: NDArray[np.float64],
           dist: NDArray[np.float64]) -> tuple[float, float] | None:
    """(x, y) in the base frame of a marker at ``height`` above the table; None if its ray misses the plane."""
    cv2 = _cv2()
    undistorted = cv2.undistortPoints(corners.reshape(4, 1, 2), K, dist).reshape(4, 2)  # normalised coordinates
    u, v = square_centre(undistorted)
    origin, ray = base_cam[:3, 3], base_cam[:3, :3] @ np.array([u, v, 1.0])
    if abs(ray[2]) < 1e-9:
        return None
    t = (height - origin[2]) / ray[2]
    if t <= 0:
        return None
    x, y, _ = origin + t * ray
    return float(x), float(y)


class MarkerCamera:
    """Object positions (on the table: z = 0, as the twin has them) and the frame, from one image a step.

    Parameters
    ----------
    grab
        Returns the current RGB image (a camera read, or a renderer in tests).
    K, dist
        Camera matrix and distortion coefficients (OpenCV's model).
    base_cam
        The camera's pose in the base frame (:func:`calibrate`).
    markers, heights
        Object -> marker id, and -> height of its marker above the table (m).
    dictionary
        ArUco dictionary name.
    """

    def __init__(self, grab: Callable[[], NDArray[np.uint8]], K: NDArray[np.float64], dist: NDArray[np.float64],
                 base_cam: NDArray[np.float64], markers: dict[str, int], heights: dict[str, float],
                 dictionary: str = "DICT_4X4_50", release: Callable[[], None] | None = None) -> None:
        self.grab, self.K, self.dist, self.base_cam = grab, K, dist, base_cam
        self.markers, self.heights = markers, heights
        self.aruco = detector(dictionary)
        self.image: NDArray[np.uint8] | None = None
        self._release = release

    def objects(self) -> dict[str, tuple[float, float, float] | None]:
        """Take a new image; every object whose marker it shows, located; the others None."""
        self.image = self.grab()
        found = find_markers(self.image, self.aruco)
        out: dict[str, tuple[float, float, float] | None] = {}
        for name, marker in self.markers.items():
            xy = locate(found[marker], self.heights[name], self.base_cam, self.K, self.dist) \
                if marker in found else None
            out[name] = None if xy is None else (*xy, 0.0)
        return out

    def frame(self, size: int) -> NDArray[np.uint8]:
        """The last image (taken by :meth:`objects`), downsampled to ``size`` x ``size``."""
        from .link import downsample

        if self.image is None:
            self.objects()
        return downsample(self.image, size)

    def close(self) -> None:
        if self._release is not None:
            self._release()


def camera_matrix(robot: Any) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """K and the distortion coefficients of a robot file."""
    fx, fy, cx, cy = robot.intrinsics
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), np.array(robot.distortion, dtype=np.float64)


def video_source(index: int) -> tuple[Callable[[], NDArray[np.uint8]], Callable[[], None]]:
    """``grab`` and ``release`` of an OpenCV camera."""
    from .link import RobotError

    cv2 = _cv2()
    capture = cv2.VideoCapture(index)
    if not capture.isOpened():
        raise RobotError(f"cannot open camera {index}; plug it in or fix camera.index in the robot file")

    def grab() -> NDArray[np.uint8]:
        ok, bgr = capture.read()
        if not ok:
            raise RobotError(f"camera {index} gave no image; check its cable, then resume")
        return np.ascontiguousarray(bgr[:, :, ::-1])

    return grab, capture.release


def open_camera(robot: Any, grab: Callable[[], NDArray[np.uint8]] | None = None) -> MarkerCamera:
    """The marker camera of a robot file (its calibration file must exist); ``grab`` overrides the camera."""
    from .link import RobotError

    path = robot.calibration_path
    try:
        with np.load(path) as saved:
            base_cam = np.array(saved["base_cam"], dtype=np.float64)
    except (OSError, ValueError, KeyError):
        raise RobotError(f"{path}: no camera calibration; run `hgrail robot calibrate --robot {robot.source}`") \
            from None
    release = None
    if grab is None:
        grab, release = video_source(robot.camera_index)
    K, dist = camera_matrix(robot)
    return MarkerCamera(grab, K, dist, base_cam, robot.markers, robot.marker_heights, robot.dictionary, release)


def calibrate_robot(robot: Any, image: NDArray[np.uint8]) -> tuple[NDArray[np.float64], float, list[int]]:
    """Calibrate from one image: the camera pose, the reprojection error and every marker id seen."""
    from .link import RobotError

    found = find_markers(image, detector(robot.dictionary))
    base_id, position = robot.base_marker
    if base_id not in found:
        seen = ", ".join(map(str, sorted(found))) or "none"
        raise RobotError(f"the base marker (id {base_id}) is not in the image (markers seen: {seen}); put it in "
                         "view of the camera, flat, at markers.base.position")
    K, dist = camera_matrix(robot)
    base_cam, error = calibrate(found[base_id], robot.base_marker_size, position, K, dist)
    return base_cam, error, sorted(found)
