"""Position error of marker perception on MuJoCo frames, at the workspace corners and centre (issue 13).

Usage: python benchmarks/marker_accuracy.py [--figure docs/robot/marker-perception.png]

The MuJoCo tabletop with ArUco markers (hgrail.envs.mujoco_markers), calibrated from its base marker;
the red cylinder is put at each point in turn and located from a 960x720 frame. Printed: the error at
each point, the calibration's camera position and reprojection error, wall and CPU time per frame.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from hgrail.envs.mujoco_markers import BASE_AT, BASE_ID, BASE_SIZE, EYE, MarkerWorld
from hgrail.robot.markers import MarkerCamera, calibrate, detector, find_markers


def points(world: MarkerWorld) -> list[tuple[str, float, float]]:
    (x0, x1), (y0, y1) = world.scenario.workspace["x"], world.scenario.workspace["y"]
    m = 0.03  # the cylinder stays inside the workspace
    return [("near left", x0 + m, y0 + m), ("near right", x1 - m, y0 + m), ("far left", x0 + m, y1 - m),
            ("far right", x1 - m, y1 - m), ("centre", (x0 + x1) / 2, (y0 + y1) / 2)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--figure", type=Path, default=None, help="write the figure here (PNG)")
    args = parser.parse_args()
    world = MarkerWorld()
    first = world.image()
    base_cam, reproj = calibrate(find_markers(first, detector("DICT_4X4_50"))[BASE_ID], BASE_SIZE, BASE_AT,
                                 world.K, np.zeros(5))
    camera = MarkerCamera(world.image, world.K, np.zeros(5), base_cam, world.ids,
                          {n: world.height(n) for n in world.ids})
    rows, frames = [], []
    wall, cpu = time.perf_counter(), time.process_time()
    for name, x, y in points(world):
        world.put_cylinder("red_cylinder", x, y)
        seen = camera.objects()["red_cylinder"]
        rows.append((name, x, y, seen))
        frames.append(camera.image)
    wall, cpu = (time.perf_counter() - wall) / len(rows), (time.process_time() - cpu) / len(rows)
    print(f"calibration: camera at {np.round(base_cam[:3, 3], 4)} (true {EYE}), reprojection {reproj:.3f} px")
    print(f"{'point':<12}{'true x, y (m)':>18}{'seen x, y (m)':>20}{'error (mm)':>12}")
    for name, x, y, seen in rows:
        err = "hidden" if seen is None else f"{1000 * math.dist(seen[:2], (x, y)):.1f}"
        where = "-" if seen is None else f"{seen[0]:.4f}, {seen[1]:.4f}"
        print(f"{name:<12}{f'{x:.3f}, {y:.3f}':>18}{where:>20}{err:>12}")
    print(f"per frame (render + detect + locate): {1000 * wall:.0f} ms wall, {1000 * cpu:.0f} ms CPU")
    if args.figure:
        figure(args.figure, frames[-1], rows, world)
        print(f"figure: {args.figure}")
    world.close()


def figure(path: Path, frame: np.ndarray, rows: list, world: MarkerWorld) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(12, 4.6), gridspec_kw={"width_ratios": [4, 3]})
    left.imshow(frame)
    left.set_title("camera frame (MuJoCo, 960x720), cylinder at the centre")
    left.axis("off")
    (x0, x1), (y0, y1) = world.scenario.workspace["x"], world.scenario.workspace["y"]
    right.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls="--", color="grey"))
    for _, x, y, seen in rows:
        right.plot(x, y, "o", ms=9, mfc="none", color="tab:blue")
        if seen is not None:
            err = 1000 * math.dist(seen[:2], (x, y))
            right.plot(seen[0], seen[1], "x", color="tab:red")
            right.annotate(f"{err:.1f} mm", (x, y), textcoords="offset points", xytext=(8 if x <= 0 else -52, 8),
                           fontsize=9)
    right.set_aspect("equal")
    right.set_xlim(x0 - 0.05, x1 + 0.05)
    right.set_ylim(y0 - 0.05, y1 + 0.05)
    right.set_xlabel("x (m, robot base frame)")
    right.set_ylabel("y (m)")
    right.set_title("red cylinder: true (o) and from its marker (x)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


if __name__ == "__main__":
    main()
