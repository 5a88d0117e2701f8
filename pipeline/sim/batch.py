"""Batched simulation: N robots sensed and stepped together, in N worlds or one shared world.

``shared_world=False``: each robot is alone in its own copy of the scenario (its own movers,
its own random streams); robot i of a batch behaves exactly as the same robot run alone with
the same world Generator. ``shared_world=True``: one world, robots see and collide with each
other. The engine "numba" (default) runs the compiled kernels, "numpy" the plain reference
(same results, much slower; used by tests and as the benchmark's reference).

One step, as :meth:`BatchSim.run` drives it (times t_k = k·dt):

1. ``readings = sim.sense()`` at t_k, then ``commands = controller(readings)``;
2. ``sim.step(commands)``: movers move to t_{k+1}; commands are clipped to the robot's limits
   and get actuator noise; every robot moves along its arc, subject to the collision rules of
   :mod:`pipeline.sim.robot`; contact counters update; time advances by dt.

Randomness: ``rng`` is one Generator (one child per world is spawned from it) or a sequence
of one Generator per world. Each world's Generator spawns five streams, in this order: start
poses, actuator noise, sensor noise, movers, sensor dropout.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.sim import batch_numpy, kernels
from pipeline.sim.movers import MoverState, RandomWalker
from pipeline.sim.noise import BufferedDraws, world_generators
from pipeline.sim.robot import COLLISION_MODES, SCITOS_G5, DiffDrive, wheels_to_twist
from pipeline.sim.scenario import Scenario, load_scenario
from pipeline.sim.sensors import ScanGeometry, Sensor, light_intensity
from pipeline.sim.world import pose_list_starts, sample_start_poses, winding_laps

#: Robot count from which the compiled engine spreads robots over the cores (below it, waking
#: the worker threads costs more than it saves). Results are the same either way.
PARALLEL_FROM = 256
Controller = Callable[[np.ndarray], np.ndarray]


@dataclass
class RunLog:
    """One run of :meth:`BatchSim.run`; row k is time t_k: the pose then, the readings sensed
    then, the command the controller gave for them, and whether the robot was in contact in
    the step that ended at t_k. ``final_poses`` is the pose after the last step.

    ``readings`` (T, N, n_outputs) and ``movers`` (T, W, K, 2) are None unless recorded;
    ``readings[..., :scan.n_beams]`` are the sensor's readings, then (``colours=True``) the
    colour ids of the beams' hits as floats (-1 = none), then (``light=True``) the light
    intensity.
    """

    t: np.ndarray
    poses: np.ndarray
    commands: np.ndarray
    contact: np.ndarray
    readings: np.ndarray | None
    movers: np.ndarray | None
    final_poses: np.ndarray
    contact_events: np.ndarray
    contact_steps: np.ndarray
    scan: ScanGeometry
    scenario: str
    dt: float
    shared_world: bool
    lap_centre: tuple[float, float] | None = None

    def laps(self) -> np.ndarray:
        """Signed laps (N,) round the scenario's ``lap_centre`` from t_0 to the final pose,
        anticlockwise positive (clockwise wall following gives negative laps)."""
        if self.lap_centre is None:
            raise ValueError(f"scenario {self.scenario!r} has no lap_centre")
        path = np.concatenate([self.poses[..., :2], self.final_poses[None, :, :2]], axis=0)
        return winding_laps(path, self.lap_centre)


class BatchSim:
    """N robots in a scenario, sensed and stepped together (see the module docstring and
    :mod:`pipeline.sim` for the arguments, the state attributes and the step order)."""

    def __init__(self, scenario: Scenario | str | Path, n_robots: int, sensor: Sensor, *,
                 rng: np.random.Generator | Sequence[np.random.Generator], dt: float = 1 / 9,
                 robot: DiffDrive = SCITOS_G5, shared_world: bool = False,
                 collision: str = "stop", engine: str = "numba", colours: bool = False,
                 light: bool = False, light_occlusion: bool = False,
                 start_poses: np.ndarray | None = None, parallel: bool | None = None,
                 laser: Sensor | None = None, friction: float = 0.0) -> None:
        if collision not in COLLISION_MODES:
            raise ValueError(f"collision {collision!r} is not one of {', '.join(COLLISION_MODES)}")
        if not friction >= 0.0:
            raise ValueError(f"friction must be ≥ 0, got {friction}")
        self.friction = float(friction)  # "slide": Coulomb coefficient at the contact
        if engine not in ("numba", "numpy"):
            raise ValueError(f"engine {engine!r} is not 'numba' or 'numpy'")
        if n_robots < 1 or not dt > 0.0:
            raise ValueError(f"need n_robots ≥ 1 and dt > 0, got {n_robots} and {dt}")
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.n_robots, self.sensor, self.robot, self.dt = int(n_robots), sensor, robot, float(dt)
        self.shared_world, self.collision, self.engine = shared_world, collision, engine
        self.colours_on, self.light_on, self.light_occlusion = colours, light, light_occlusion
        self.n_worlds = 1 if shared_world else self.n_robots
        self.world_of = (np.zeros if shared_world else np.arange)(self.n_robots).astype(np.int64)
        per_world = 1 if not shared_world else self.n_robots
        # A second sensor (a laser beside the sonar ring) draws from a sixth and seventh stream:
        # spawning more children leaves the first five as they were.
        streams = [g.spawn(7 if laser is not None else 5)
                   for g in world_generators(rng, self.n_worlds)]
        self._start_rngs = [s[0] for s in streams]
        self._actuator = BufferedDraws([s[1] for s in streams], 2 * per_world, "normal")
        self._sensor_noise = BufferedDraws([s[2] for s in streams], sensor.n_beams * per_world,
                                           sensor.noise_kind)
        self._dropout = BufferedDraws([s[4] for s in streams], sensor.n_beams * per_world, "unit")
        mover_rngs = [s[3] for s in streams]
        n_walkers = sum(isinstance(m, RandomWalker) for m in self.scenario.movers)
        self._turns = BufferedDraws(mover_rngs, n_walkers, "normal")
        self.movers = MoverState(self.scenario.movers, self.n_worlds, mover_rngs, self._turns,
                                 reactive=self.scenario.people == "reactive",
                                 walls=self.scenario.scene.segments, robot_radius=robot.radius,
                                 circles=self.scenario.scene.circles)
        origins, directions = sensor.rays()
        self._ray_origins = np.ascontiguousarray(origins, dtype=np.float64)
        self._ray_dirs = np.ascontiguousarray(directions, dtype=np.float64)
        self.laser = laser
        if laser is not None:
            lo, ld = laser.rays()
            self._laser_rays = (np.ascontiguousarray(lo, dtype=np.float64),
                                np.ascontiguousarray(ld, dtype=np.float64))
            self._laser_noise = BufferedDraws([s[5] for s in streams],
                                              laser.n_beams * per_world, laser.noise_kind)
            self._laser_dropout = BufferedDraws([s[6] for s in streams],
                                                laser.n_beams * per_world, "unit")
        if parallel is None:
            parallel = self.n_robots >= PARALLEL_FROM
        self._parallel = engine == "numba" and parallel
        r = robot
        self._drive = np.array([r.v_max, r.omega_max, r.noise_v, r.noise_omega])
        self._noisy_drive = r.noise_v > 0.0 or r.noise_omega > 0.0
        self._no_eps = np.zeros((self.n_robots, 2))
        self.poses = np.zeros((self.n_robots, 3))
        self.colours = np.full((self.n_robots, sensor.n_beams), -1, dtype=np.int64)
        self.reset(start_poses)

    # ---- state --------------------------------------------------------------------------

    def reset(self, start_poses: np.ndarray | None = None) -> np.ndarray:
        """Time 0, movers at their starts, contact counters cleared, robots at ``start_poses``
        (N, 3) or, when None, at the scenario's pose list or random collision-free poses in
        its start regions (heading as the scenario's ``[start] heading`` says)."""
        self.time, self.steps = 0.0, 0
        self.movers.reset()
        self.contact = np.zeros(self.n_robots, dtype=bool)
        self.contact_events = np.zeros(self.n_robots, dtype=np.int64)
        self.contact_steps = np.zeros(self.n_robots, dtype=np.int64)
        if start_poses is not None:
            poses = np.array(start_poses, dtype=np.float64).reshape(self.n_robots, 3)
        elif self.scenario.start.poses is not None:
            poses = pose_list_starts(self.scenario, self.n_robots)
        else:
            poses = np.vstack([sample_start_poses(self.scenario, n, g, self.robot.radius,
                                                  self._mover_circles(w))
                               for w, (n, g) in enumerate(self._robots_per_world())])
        self.poses = np.ascontiguousarray(poses)
        return self.poses

    def _robots_per_world(self):
        if self.shared_world:
            return [(self.n_robots, self._start_rngs[0])]
        return [(1, g) for g in self._start_rngs]

    def _mover_circles(self, world: int) -> np.ndarray:
        return np.column_stack([self.movers.positions[world], self.movers.radii])

    @property
    def n_outputs(self) -> int:
        """Columns of :meth:`sense`: beams, then beam colours, then light, then the laser's
        beams (each when enabled)."""
        laser = 0 if self.laser is None else self.laser.n_beams
        return self.sensor.n_beams * (2 if self.colours_on else 1) + int(self.light_on) + laser

    # ---- sensing ------------------------------------------------------------------------

    def sense(self) -> np.ndarray:
        """Readings (N, n_outputs) at the current poses; also sets :attr:`colours` (N, B)."""
        ranges, colours = self._cast(self.sensor, self._ray_origins, self._ray_dirs)
        self.colours = colours
        out = self._read(self.sensor, ranges, self._sensor_noise, self._dropout)
        if not (self.colours_on or self.light_on or self.laser is not None):
            return out
        parts = [out]
        if self.colours_on:
            parts.append(colours.astype(np.float64))
        if self.light_on:
            parts.append(self.light()[:, None])
        if self.laser is not None:
            laser_ranges, _ = self._cast(self.laser, *self._laser_rays)
            parts.append(self._read(self.laser, laser_ranges, self._laser_noise,
                                    self._laser_dropout))
        return np.hstack(parts)

    def _cast(self, sensor: Sensor, origins: np.ndarray, directions: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
        """Raw ranges and hit colours (N, n_beams) of ``sensor``'s rays at the current poses."""
        scene = self.scenario.scene
        args = (self.poses, self.world_of, origins, directions, sensor.rays_per_beam,
                float(sensor.max_range))
        dyn = (self.movers.positions, self.movers.radii, self.movers.colours, self.shared_world,
               float(self.robot.radius), self.robot.colour_id)
        if self.engine != "numba":
            return batch_numpy.sense(*args, scene, *dyn)
        ranges = np.empty((self.n_robots, sensor.n_beams))
        colours = np.empty((self.n_robots, sensor.n_beams), dtype=np.int64)
        kernel = kernels.sense_parallel if self._parallel else kernels.sense_serial
        kernel(*args, scene.segments, scene.segment_colours, scene.circles,
               scene.circle_colours, *dyn, ranges, colours)
        return ranges, colours

    def _read(self, sensor: Sensor, ranges: np.ndarray, noise: BufferedDraws,
              dropout: BufferedDraws) -> np.ndarray:
        shape = (self.n_robots, sensor.n_beams)
        eps = noise().reshape(shape) if sensor.noise_scale > 0.0 else None
        u = dropout().reshape(shape) if sensor.dropout > 0.0 else None
        return sensor.readings(ranges, eps, u)

    def light(self) -> np.ndarray:
        """Light intensity (N,) at the robot centres: Σ intensity / d² over the scenario's
        lights, with walls and static obstacles in the way blocking when ``light_occlusion``."""
        occluders = self.scenario.scene if self.light_occlusion else None
        return light_intensity(self.poses[:, :2], self.scenario.lights, occluders)

    # ---- stepping -----------------------------------------------------------------------

    def step(self, commands: np.ndarray) -> None:
        """Advance every robot by dt under commands (N, 2) of (v m/s, ω rad/s)."""
        commands = np.ascontiguousarray(commands, dtype=np.float64)
        if commands.shape != (self.n_robots, 2):
            raise ValueError(f"commands must have shape ({self.n_robots}, 2), got "
                             f"{commands.shape}")
        eps = self._actuator().reshape(self.n_robots, 2) if self._noisy_drive else self._no_eps
        self.steps += 1
        self.time = self.steps * self.dt
        if self.movers.count:
            self.movers.advance(self.time, self.dt, self._robots_by_world())
        scene, m = self.scenario.scene, self.movers
        args = (self.poses, commands, eps, self._drive, self.dt, self.world_of)
        slide = self.friction if self.collision == "slide" else -1.0
        state = (self.shared_world, float(self.robot.radius), slide,
                 self.contact, self.contact_events, self.contact_steps)
        if self.engine == "numba":
            kernel = (kernels.step_parallel if self._parallel and not self.shared_world
                      else kernels.step_serial)
            kernel(*args, scene.segments, scene.circles, m.positions, m.radii, *state)
        else:
            batch_numpy.step(*args, scene, m.positions, m.radii, *state)

    def _robots_by_world(self) -> np.ndarray:
        """Robot centres (W, R, 2) per world, for people who react to robots."""
        if self.shared_world:
            return self.poses[None, :, :2]
        return self.poses[:, None, :2]

    def step_wheels(self, wheels: np.ndarray) -> None:
        """:meth:`step` with wheel speeds (N, 2) of (left, right) in m/s."""
        self.step(wheels_to_twist(wheels, self.robot.wheel_base))

    # ---- closed loop --------------------------------------------------------------------

    def run(self, controller: Controller, n_steps: int, record: bool = True,
            record_readings: bool = False, record_movers: bool = False) -> RunLog:
        """Sense, ask ``controller(readings) -> commands (N, 2)``, step; ``n_steps`` times,
        from the current state (call :meth:`reset` first for a fresh start)."""
        T = n_steps if record else 0
        N = self.n_robots
        t = np.empty(T)
        poses, commands = np.empty((T, N, 3)), np.empty((T, N, 2))
        contact = np.empty((T, N), dtype=bool)
        readings = np.empty((T, N, self.n_outputs)) if record and record_readings else None
        movers = (np.empty((T, self.n_worlds, self.movers.count, 2))
                  if record and record_movers else None)
        for k in range(n_steps):
            observed = self.sense()
            command = np.asarray(controller(observed), dtype=np.float64)
            if record:
                t[k], poses[k], contact[k] = self.time, self.poses, self.contact
                commands[k] = command
                if readings is not None:
                    readings[k] = observed
                if movers is not None:
                    movers[k] = self.movers.positions
            self.step(command)
        return RunLog(t=t, poses=poses, commands=commands, contact=contact, readings=readings,
                      movers=movers, final_poses=self.poses.copy(),
                      contact_events=self.contact_events.copy(),
                      contact_steps=self.contact_steps.copy(), scan=self.sensor.scan,
                      scenario=self.scenario.name, dt=self.dt, shared_world=self.shared_world,
                      lap_centre=self.scenario.lap_centre)
