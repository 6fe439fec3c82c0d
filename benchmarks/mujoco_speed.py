"""Speed of ``hgrail/UR5eTabletop-v0`` (issue 6, target >= 150 agent-facing steps/s on one core).

Usage: python benchmarks/mujoco_speed.py [--steps N] [--repeats R]

1. Agent-facing steps per second, render included: the env stepped with random actions at the agent's
   time scales (a partial reset every 70 steps, a full one every 560), best of R repeats; with the cost
   split into physics (the mocap-weld move and the gripper reflexes), render (the 64x64 top view,
   cached by what it shows), IK (the arm placed at each reset) and the rest (perception, contacts, rules).
2. Render cost without the cache: the 64x64 agent view and the 640x480 perspective view.
3. The controller choice for one 5 cm move (6 directions): the mocap weld of the env vs damped least
   squares IK on MuJoCo's Jacobian driving the unmodified Menagerie position actuators; mink's IK if it is
   installed (it is not a dependency: ``pip install mink`` to include it).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from typing import Any

import numpy as np
from reproduce_speed import cpu_counters, steal_share  # this folder's helpers (run as a script)

from hgrail.envs.mujoco_scene import import_mujoco, robot_model_paths
from hgrail.envs.ur5e_tabletop_v0 import UR5eTabletopEnv

MOVES = [np.array(v, dtype=np.float64) * 0.05 for v in
         ([1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1])]


def timed(obj: Any, name: str, totals: dict[str, float]) -> None:
    """Wrap ``obj.name`` so that its wall time adds up in ``totals[name]``."""
    inner = getattr(obj, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            totals[name] += time.perf_counter() - t0

    setattr(obj, name, wrapper)


def one_run(seed: int, steps: int) -> tuple[float, dict[str, float], float, int, float]:
    """Wall time, time per part, physics steps per env step, renders and CPU time of one rollout."""
    totals: dict[str, float] = defaultdict(float)
    env = UR5eTabletopEnv()
    for name in ("_simulate", "_solve_ik"):
        timed(env, name, totals)
    timed(env._camera, "frame", totals)
    counts = {"renders": 0, "physics": 0}
    render, step = env._camera.renderer.render, env.step

    def counting_render():
        counts["renders"] += 1
        return render()

    def counting_step(action):
        t_sim = env.data.time
        out = step(action)
        counts["physics"] += round((env.data.time - t_sim) / env.model.opt.timestep)
        return out

    env._camera.renderer.render, env.step = counting_render, counting_step
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, 3)).astype(np.float32)
    env.reset(seed=seed)
    env._camera.cache.clear()
    start, cpu = time.perf_counter(), time.process_time()
    for i in range(steps):
        env.step(actions[i])
        if i % 70 == 69:
            env.reset(options=None if i % 560 == 559 else {"partial": True})
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    env.close()
    return wall, dict(totals), counts["physics"] / steps, counts["renders"], cpu


def agent_facing(steps: int, repeats: int) -> None:
    counters = cpu_counters()
    best = min((one_run(r, steps) for r in range(repeats)), key=lambda run: run[0])
    wall, totals, per_step, renders, cpu = best
    print(f"1. agent-facing: {steps / wall:,.0f} steps/s wall, {steps / cpu:,.0f} per CPU second "
          f"(best of {repeats} x {steps} steps, render included; stolen meanwhile: "
          f"{steal_share(counters, cpu_counters())})")
    split = {"physics (weld move + gripper)": totals["_simulate"], "render 64x64 (cached)": totals["frame"],
             "IK at resets": totals["_solve_ik"]}
    split["rest (perception, contacts, rules)"] = wall - sum(split.values())
    for name, seconds in split.items():
        print(f"   {name:<36}{1e3 * seconds / steps:7.3f} ms/step {100 * seconds / wall:5.1f} %")
    print(f"   renders: {renders} of {steps} steps ({100 * renders / steps:.1f} %); "
          f"{per_step:.1f} physics steps (2 ms) per env step")


def render_cost(n: int = 200) -> None:
    env = UR5eTabletopEnv()
    env.reset(seed=0)
    cam, what = env._camera, (env.data, env.scene.state, env.scene.absent)
    t0 = time.perf_counter()
    for _ in range(n):
        cam.cache.clear()
        cam.frame(*what)
    top = (time.perf_counter() - t0) / n
    env.render_view("perspective")
    t0 = time.perf_counter()
    for _ in range(20):
        env.render_view("perspective")
    persp = (time.perf_counter() - t0) / 20
    print(f"2. render without cache: top 64x64 objects only {1e3 * top:.2f} ms ({1 / top:,.0f} fps); "
          f"perspective 640x480 with robot {1e3 * persp:.1f} ms")
    env.close()


def weld_moves(env: UR5eTabletopEnv) -> tuple[float, float, float]:
    """Physics steps, wall ms and final error of a 5 cm env step (fingertips from the table's middle)."""
    counts, walls, errors = [], [], []
    for move in MOVES:
        env.reset(seed=0)
        env._place_arm(np.array([0.0, 0.55, 0.15]), None)
        env._sync()
        start, t_sim = env._ee.copy(), env.data.time
        t0 = time.perf_counter()
        env.step((move / 0.05).astype(np.float32))
        walls.append(1e3 * (time.perf_counter() - t0))
        counts.append((env.data.time - t_sim) / env.model.opt.timestep)
        errors.append(float(np.abs(env._ee - (start + move)).max()))
    return float(np.mean(counts)), float(np.mean(walls)), float(np.max(errors))


def actuated_model(mj: Any) -> Any:
    """The Menagerie UR5e (its own position actuators) with the 2F-85, gravity compensated, on a table."""
    ur5e, gripper_xml = robot_model_paths()
    spec = mj.MjSpec()
    spec.option.integrator = mj.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone, spec.option.impratio = mj.mjtCone.mjCONE_ELLIPTIC, 10
    arm, gripper = mj.MjSpec.from_file(str(ur5e)), mj.MjSpec.from_file(str(gripper_xml))
    gripper.body("base").add_site(name="tip", pos=[0, 0, 0.16])
    arm.option.cone, arm.option.impratio = gripper.option.cone, gripper.option.impratio
    for key in list(arm.keys):
        arm.delete(key)
    arm.attach(gripper, prefix="g/", site=arm.site("attachment_site"))
    for body in arm.bodies:
        body.gravcomp = 1
    spec.worldbody.add_frame().attach_body(arm.body("base"), "ur/", "")
    return spec.compile()


def dls(mj: Any, m: Any, d: Any, k: Any, site: int, body: int, target: np.ndarray, down: np.ndarray,
        tol: float = 1e-4) -> tuple[np.ndarray, int]:
    """Damped least squares (lambda 0.05) on position and orientation, on the scratch data ``k``;
    returns the arm angles and the iterations."""
    k.qpos[:] = d.qpos
    jp, jr, err, quat, neg, dq = np.zeros((3, m.nv)), np.zeros((3, m.nv)), np.zeros(6), np.zeros(4), np.zeros(4), \
        np.zeros(3)
    for it in range(50):
        mj.mj_kinematics(m, k)
        mj.mj_comPos(m, k)
        err[:3] = target - k.site_xpos[site]
        mj.mju_mat2Quat(quat, k.xmat[body])
        mj.mju_negQuat(neg, quat)
        mj.mju_mulQuat(quat, down, neg)
        mj.mju_quat2Vel(dq, quat, 1.0)
        err[3:] = dq
        if float(np.abs(err).max()) < tol:
            return k.qpos[:6].copy(), it
        mj.mj_jacSite(m, k, jp, jr, site)
        jac = np.vstack([jp[:, :6], jr[:, :6]])
        k.qpos[:6] += jac.T @ np.linalg.solve(jac @ jac.T + 0.05**2 * np.eye(6), err)
    return k.qpos[:6].copy(), 50


def dls_moves(mj: Any, env: UR5eTabletopEnv) -> tuple[float, float, float, float]:
    """IK ms per solve, iterations, physics steps to within 2 mm, and their wall ms (actuated arm)."""
    m = actuated_model(mj)
    d, scratch = mj.MjData(m), mj.MjData(m)
    site, body = m.site("ur/g/tip").id, m.body("ur/g/base").id
    start_q = env._solve_ik(np.array([0.0, 0.55, 0.15]))
    solve_ms, iters, steps, walls = [], [], [], []
    for move in MOVES:
        mj.mj_resetData(m, d)
        d.qpos[:6] = d.ctrl[:6] = start_q
        mj.mj_forward(m, d)
        target = d.site_xpos[site] + move
        best = np.inf
        for _ in range(10):  # the least disturbed of 10 solves
            t0 = time.perf_counter()
            q, it = dls(mj, m, d, scratch, site, body, target, env._down)
            best = min(best, time.perf_counter() - t0)
        solve_ms.append(1e3 * best)
        iters.append(it)
        d.ctrl[:6] = q
        t0 = time.perf_counter()
        n = 0
        while float(np.abs(d.site_xpos[site] - target).max()) > 0.002 and n < 5000:
            mj.mj_step(m, d)
            n += 1
        walls.append(1e3 * (time.perf_counter() - t0))
        steps.append(n)
    return float(np.mean(solve_ms)), float(np.mean(iters)), float(np.mean(steps)), float(np.mean(walls))


def controllers() -> None:
    mj = import_mujoco()
    env = UR5eTabletopEnv()
    steps, wall, error = weld_moves(env)
    print("3. one 5 cm move, mean of 6 directions:")
    print(f"   mocap weld (env step)          {steps:6.0f} physics steps  {wall:6.1f} ms  "
          f"final error {1e3 * error:.2f} mm")
    solve, iters, n, walls = dls_moves(mj, env)
    print(f"   DLS IK + Menagerie actuators   {n:6.0f} physics steps  {walls:6.1f} ms  + IK {solve:.3f} ms "
          f"({iters:.1f} iterations) to reach 2 mm")
    try:
        import mink
    except ImportError:
        print("   mink: not installed (feasibility.md §1 measured 0.76 ms per solve_ik iteration, 2 per move)")
    else:
        solve, iters = mink_moves(mink, env)
        print(f"   mink solve_ik (daqp)                           IK {solve:.3f} ms ({iters:.1f} iterations) "
              "per 5 cm move, then the same tracking as DLS")
    env.close()


def mink_moves(mink: Any, env: UR5eTabletopEnv) -> tuple[float, float]:
    """mink's differential IK on the env's model (fingertip site, position and orientation): ms per
    solve of a 5 cm move (iterations of solve_ik + integrate until 0.1 mm) and the iterations."""
    m, site = env.model, "ur/g/tip"
    start_q = env.data.qpos.copy()
    start_q[env.sm.arm_qpos] = env._solve_ik(np.array([0.0, 0.55, 0.15]))
    config = mink.Configuration(m)
    task = mink.FrameTask(frame_name=site, frame_type="site", position_cost=1.0, orientation_cost=1.0)
    times, iters = [], []
    for move in MOVES:
        config.update(start_q)
        target = config.get_transform_frame_to_world(site, "site").translation() + move
        task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(env._down.copy()), target))
        best = np.inf
        for _ in range(10):  # the least disturbed of 10 solves
            config.update(start_q)
            t0 = time.perf_counter()
            it = 0
            while it < 50:
                it += 1
                velocity = mink.solve_ik(config, [task], 1.0, solver="daqp", damping=1e-3)
                config.integrate_inplace(velocity, 1.0)
                reached = config.get_transform_frame_to_world(site, "site").translation()
                if float(np.abs(reached - target).max()) < 1e-4:
                    break
            best = min(best, time.perf_counter() - t0)
        times.append(1e3 * best)
        iters.append(it)
    return float(np.mean(times)), float(np.mean(iters))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    mj = import_mujoco()
    print(f"mujoco {mj.__version__}, one process, MUJOCO_GL={__import__('os').environ['MUJOCO_GL']}")
    agent_facing(args.steps, args.repeats)
    render_cost()
    controllers()


if __name__ == "__main__":
    main()
