"""Benchmark: the built-in simulator (pipeline.sim) against IR-SIM and against its numpy engine.

* ``sim_single_robot_vs_irsim`` — one robot in arena_box (4 m arena, central 1.25 m box) for
  36,000 steps of dt = 1/9 s, sensing 24 beams every step, driven by the same open-loop command
  sequence in both simulators: square laps round the box made of straight runs and turns on the
  spot, on which Euler (IR-SIM) and exact-arc (ours) integration agree, so both drive the same
  trajectory. IR-SIM (``ir-sim`` on PyPI, an optional bench dependency) runs headless with a
  24-beam ``lidar2d`` whose beams point where the sonars do. Ours runs ``BatchSim.run`` with the
  SCITOS sonar ring (3 rays per 15° cone, 72 rays). As a check, our ray casting of IR-SIM's own
  poses with 24 single rays must reproduce IR-SIM's ranges.
* ``sim_batched_50_robots`` / ``sim_batched_1000_robots`` — 50 (1000) robots in independent
  copies of arena_box, sonar ring, a reactive numpy controller in the loop, poses and contacts
  recorded; reference: the same simulator with ``engine="numpy"`` (the plain-numpy batch),
  measured on a shorter run.
* ``sim_numba_first_call`` — time to the first sensed-and-stepped batch in a fresh process:
  from the on-disk numba cache (ours) vs compiling from scratch (reference).
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline.sim import BatchSim, Laser, SonarRing, load_scenario
from pipeline.sim.kernels import cast_rays

ROOT = Path(__file__).resolve().parents[1]
DT = 1 / 9
N_STEPS = 36_000
RADIUS = 0.29

IRSIM_WORLD = """
world:
  height: 4
  width: 4
  step_time: {dt!r}
  sample_time: {dt!r}
  offset: [0, 0]
  collision_mode: 'stop'
  control_mode: 'auto'
robot:
  - kinematics: {{name: 'diff'}}
    shape: {{name: 'circle', radius: {radius}}}
    state: [{x}, {y}, {theta}]
    vel_max: [1.0, 3.0]
    vel_min: [-1.0, -3.0]
    sensors:
      - type: 'lidar2d'
        range_min: 0
        range_max: 5.0
        angle_range: {angle_range!r}
        number: 24
        offset: [0, 0, {yaw!r}]
        noise: False
obstacle:
  - shape: {{name: 'linestring', vertices: [[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]]}}
    state: [0, 0, 0]
    kinematics: {{name: 'static'}}
  - shape: {{name: 'rectangle', length: 1.25, width: 1.25}}
    state: [2, 2, 0]
    kinematics: {{name: 'static'}}
"""
START = (0.7, 0.7, 0.0)


def square_laps(n_steps: int) -> np.ndarray:
    """(n_steps, 2) commands: 2.6 m straight at 0.3 m/s (78 steps), 90° left on the spot at
    π/2 rad/s (9 steps), repeated: square laps 0.7 m from the walls, 0.675 m from the box."""
    lap = [[0.3, 0.0]] * 78 + [[0.0, math.pi / 2]] * 9
    lap = np.array(lap * 4)
    return np.tile(lap, (n_steps // len(lap) + 1, 1))[:n_steps]


def irsim_env():
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        import irsim  # it reports the matplotlib backends it cannot use

    # 24 beams over 345° from -172.5°, turned by +7.5°: -165°, -150°, ..., 180° (the sonars).
    text = IRSIM_WORLD.format(dt=DT, radius=RADIUS, x=START[0], y=START[1], theta=START[2],
                              angle_range=2 * math.pi * 23 / 24, yaw=math.pi / 24)
    with tempfile.TemporaryDirectory() as tmp:
        world = Path(tmp) / "arena_box.yaml"
        world.write_text(text)
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            return irsim.make(str(world), headless=True, log_level="ERROR")


def irsim_chunk(env, commands: np.ndarray, poses: np.ndarray, ranges: np.ndarray) -> float:
    """Step IR-SIM through ``commands``, keeping the pose and lidar ranges before each step;
    returns the seconds taken."""
    actions = [np.array([[v], [w]]) for v, w in commands]
    start = time.perf_counter()
    for k, action in enumerate(actions):
        poses[k] = env.robot.state[:3, 0]
        ranges[k] = env.get_lidar_scan()["ranges"]
        env.step(action)
    return time.perf_counter() - start


def ours_sim(sensor) -> BatchSim:
    sim = BatchSim("arena_box", 1, sensor, rng=np.random.default_rng(0), dt=DT,
                   start_poses=np.array([START]))
    sim.run(lambda r: np.zeros((1, 2)), 3)  # warm-up (kernels load from the numba cache)
    sim.reset(np.array([START]))
    return sim


def ours_chunk(sim: BatchSim, commands: np.ndarray, poses: np.ndarray) -> float:
    feed = iter(commands[:, None, :])
    start = time.perf_counter()
    log = sim.run(lambda r: next(feed), len(commands))
    seconds = time.perf_counter() - start
    poses[:] = log.poses[:, 0]
    return seconds


def ranges_at(poses: np.ndarray) -> np.ndarray:
    """Our ray casting from given poses: 24 single rays from the centre, nothing -> 5.0."""
    scene = load_scenario("arena_box").scene
    angles = poses[:, 2:3] + (np.arange(24) - 12) * (2 * math.pi / 24)
    directions = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    origins = np.broadcast_to(poses[:, None, :2], directions.shape)
    dist, _ = cast_rays(origins, directions, scene, 5.0)
    return np.where(np.isfinite(dist), dist, 5.0)


def single_robot_entry(chunks: int = 6) -> dict:
    """Both simulators drive the same laps, in alternating chunks so that a change of machine
    load during the run hits both alike."""
    commands = square_laps(N_STEPS)
    single = Laser(angle_min=-math.pi, angle_increment=math.pi / 12, n_beams=24, range_min=0.0,
                   range_max=5.0, no_return="max")
    env, ours, one_ray = irsim_env(), ours_sim(SonarRing()), ours_sim(single)
    ir_poses, ir_ranges = np.empty((N_STEPS, 3)), np.empty((N_STEPS, 24))
    our_poses, scratch = np.empty((N_STEPS, 3)), np.empty((N_STEPS, 3))
    ir_s = our_s = one_ray_s = 0.0
    edges = np.linspace(0, N_STEPS, chunks + 1).astype(int)
    for part in (slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)):
        ir_s += irsim_chunk(env, commands[part], ir_poses[part], ir_ranges[part])
        our_s += ours_chunk(ours, commands[part], our_poses[part])
        one_ray_s += ours_chunk(one_ray, commands[part], scratch[part])
    if env.robot.collision or ours.contact_steps[0]:
        raise AssertionError("a robot touched something: the square laps are not free")
    ir_ranges = np.roll(ir_ranges, 1, axis=1)  # IR-SIM's beam at 180° is our S1
    pose_gap = np.abs(our_poses[:, :2] - ir_poses[:, :2]).max()
    range_gap = np.abs(ranges_at(ir_poses) - ir_ranges).max()
    if pose_gap > 1e-6 or range_gap > 1e-6:
        raise AssertionError(f"IR-SIM and ours disagree: poses by {pose_gap}, ranges by "
                             f"{range_gap}")
    ours_rate, ir_rate = N_STEPS / our_s, N_STEPS / ir_s
    return {
        "name": "sim_single_robot_vs_irsim",
        "what": (
            f"1 robot, arena_box, {N_STEPS:,} steps of 1/9 s, the same open-loop square laps "
            f"in both (max pose difference {pose_gap:.1e} m), in {chunks} alternating chunks; "
            f"sensing every step: ours the SCITOS sonar ring (24 cones x 3 rays) via "
            f"BatchSim.run with recording, IR-SIM 2.12 headless with a 24-beam lidar2d read "
            f"every step; our ray casting of IR-SIM's poses matches its ranges to "
            f"{range_gap:.1e} m. Ours with 24 single rays: {N_STEPS / one_ray_s:,.0f} steps/s"
        ),
        "ours": ours_rate,
        "reference": ir_rate,
        "unit": "steps/s",
        "ratio": ours_rate / ir_rate,
    }


def avoider(readings: np.ndarray) -> np.ndarray:
    """Reactive obstacle avoidance on the sonar ring: slow down and turn to the freer side."""
    front = readings[:, 10:15].min(axis=1)
    left, right = readings[:, 15:20].mean(axis=1), readings[:, 5:10].mean(axis=1)
    v = np.clip(0.5 * (front - 0.25), 0.0, 0.4)
    w = np.where(front < 0.8, np.where(left > right, 1.2, -1.2), 0.3 * (left - right))
    return np.column_stack([v, w])


def batch_sim(n_robots: int, engine: str) -> BatchSim:
    sim = BatchSim("arena_box", n_robots, SonarRing(), rng=np.random.default_rng(1), dt=DT,
                   engine=engine)
    sim.run(avoider, 3)
    return sim


def timed_run(sim: BatchSim, n_steps: int) -> float:
    start = time.perf_counter()
    sim.run(avoider, n_steps)
    return time.perf_counter() - start


def batch_entry(n_robots: int, n_steps: int, ref_steps: int, chunks: int = 6) -> dict:
    """Ours and the numpy reference in alternating chunks (the same machine load for both)."""
    ours, reference = batch_sim(n_robots, "numba"), batch_sim(n_robots, "numpy")
    our_s = ref_s = 0.0
    for _ in range(chunks):
        our_s += timed_run(ours, n_steps // chunks)
        ref_s += timed_run(reference, ref_steps // chunks)
    ours_rate = n_robots * (n_steps // chunks) * chunks / our_s
    ref_rate = n_robots * (ref_steps // chunks) * chunks / ref_s
    contacts = int(ours.contact_steps.sum())
    return {
        "name": f"sim_batched_{n_robots}_robots",
        "what": (
            f"{n_robots} robots x {n_steps:,} steps ({ours_rate:,.0f} robot-steps/s, "
            f"{our_s:.1f} s on {os.cpu_count()} cores, prange over robots "
            f"{'on' if ours._parallel else 'off'}) in independent arena_box worlds, SCITOS "
            f"sonar ring (72 rays) sensed every step, reactive numpy controller in the loop, "
            f"poses and contacts recorded ({contacts:,} robot-steps in contact); reference: "
            f"the same simulator with engine='numpy' over {ref_steps:,} steps "
            f"({ref_s:.1f} s), alternating with ours in {chunks} chunks"
        ),
        "ours": ours_rate,
        "reference": ref_rate,
        "unit": "robot-steps/s",
        "ratio": ours_rate / ref_rate,
    }


FIRST_CALL = """
import time
start = time.perf_counter()
import numpy as np
from pipeline.sim import BatchSim, SonarRing
for n in (1, 64):
    sim = BatchSim("arena_box", n, SonarRing(), rng=np.random.default_rng(0))
    sim.sense()
    sim.step(np.zeros((n, 2)))
print(time.perf_counter() - start)
"""


def first_call_seconds(cache_dir: str) -> float:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run([sys.executable, "-c", FIRST_CALL], env=env, cwd=ROOT, check=True,
                         capture_output=True, text=True)
    return float(out.stdout.strip().splitlines()[-1])


def compile_entry() -> dict:
    with tempfile.TemporaryDirectory() as cache:
        cold = first_call_seconds(cache)
        warm = first_call_seconds(cache)
    return {
        "name": "sim_numba_first_call",
        "what": (
            "fresh process: import pipeline.sim, build a 1- and a 64-robot BatchSim, sense "
            "and step once each (serial and parallel kernels); ours = numba kernels loaded "
            "from the cache=True on-disk cache, reference = compiled from scratch (empty "
            "NUMBA_CACHE_DIR); ratio = reference / ours"
        ),
        "ours": warm,
        "reference": cold,
        "unit": "s",
        "ratio": cold / warm,
    }


def run() -> list[dict]:
    entries = [compile_entry()]
    if importlib.util.find_spec("irsim") is None:
        print("bench_sim: ir-sim is not installed (pip install ir-sim==2.12.0, an optional "
              "bench dependency): sim_single_robot_vs_irsim skipped", file=sys.stderr)
    else:
        entries.append(single_robot_entry())
    entries.append(batch_entry(50, N_STEPS, ref_steps=1_200))
    entries.append(batch_entry(1000, 3_000, ref_steps=60))
    return entries


if __name__ == "__main__":
    for entry in run():
        print(entry)
