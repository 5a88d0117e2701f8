"""Built-in 2-D robot simulator: round differential-drive robots, ray-cast range sensors,
static and moving obstacles, batched over many robots. It never imports a model: a controller
is any callable ``readings (N, n_outputs) -> commands (N, 2)``.

Quick start::

    import numpy as np
    from pipeline.sim import BatchSim, SonarRing

    sim = BatchSim("uci_room", 50, SonarRing(), rng=np.random.default_rng(0))
    log = sim.run(controller, 36_000)            # RunLog of arrays (see below)
    log.poses.shape, log.contact.shape, log.laps()

Conventions: metres, seconds, radians; angles anticlockwise, 0 = ahead; a pose is (x, y, θ) with
θ in (-π, π]; a command is (v m/s, ω rad/s); time t_k = k·dt.

Simulator — :class:`BatchSim` (``pipeline/sim/batch.py``)
------------------------------------------------------------
``BatchSim(scenario, n_robots, sensor, *, rng, dt=1/9, robot=SCITOS_G5, shared_world=False,
collision="stop", engine="numba", colours=False, light=False, light_occlusion=False,
start_poses=None, parallel=None, laser=None)``

* ``scenario``: a :class:`Scenario`, a shipped name (``list_scenarios()``) or a ``.toml`` path.
* ``sensor``: :class:`SonarRing`, :class:`Laser` (or :func:`hokuyo_240`, :func:`lds_360`),
  :class:`IRRing`. ``robot``: a :class:`DiffDrive` (:data:`SCITOS_G5`, :data:`FOOTBOT`).
* ``rng``: a ``np.random.Generator`` (one child is spawned per world) or a sequence of one
  Generator per world. All randomness (start poses, actuator and sensor noise, random walkers)
  comes from these, drawn outside the kernels: results are deterministic, and robot i of a batch
  of independent worlds equals a 1-robot run given ``rng=[np.random.default_rng(s).spawn(N)[i]]``
  when the batch had ``rng=np.random.default_rng(s)``.
* ``shared_world=False``: each robot alone in its own copy of the world (own movers); ``True``:
  one world, robots see each other (colour ``robot.colour``) and collide (in robot order).
* ``collision``: ``"stop"`` (a step into an obstacle is rejected; the heading still turns) or
  ``"slide"`` (only the part of the step tangential to the obstacle is made; with
  ``friction`` μ > 0 that part shrinks by μ times the blocked push into the obstacle,
  Coulomb friction, down to 0: ARGoS' dynamics2d has μ = 0.7 × 0.1 for a foot-bot on a wall).
* ``engine="numpy"`` runs the plain-numpy reference (same results, slower); ``parallel`` forces
  the compiled kernels' prange over robots on/off (default: on from 256 robots).
* ``colours=True`` / ``light=True`` append columns to the readings (see :meth:`BatchSim.sense`).
* ``start_poses`` (N, 3): where :meth:`BatchSim.reset` puts the robots at construction.
* ``laser``: a second sensor (a :class:`Laser` beside the sonar ring, as on the SCITOS G5):
  its readings are appended after everything else in :meth:`BatchSim.sense` (own noise and
  dropout streams, the sixth and seventh of each world). The danger-aware safety layer
  (``pipeline/sim/safety.py``: ``SafetyLayer(controller, laser, n_inner, dt, policy)``, and the
  pure ``safety_override(commands, left_state, right_state, left_nearest, right_nearest,
  policy)``) reads them.

State (arrays of the current step): ``poses`` (N, 3) float, ``contact`` (N,) bool (in contact
during the last step), ``contact_events`` (N,) int (free → contact transitions),
``contact_steps`` (N,) int (steps in contact), ``time`` float (s), ``steps`` int, ``colours``
(N, n_beams) int (colour id of each beam's hit at the last :meth:`sense`, -1 = none),
``movers.positions`` (W, K, 2) (W = N independent worlds or 1 shared; K movers),
``n_worlds``, ``n_outputs``.

* ``reset(start_poses=None) -> poses``: time 0, movers to their starts, counters cleared; robots
  at ``start_poses`` (N, 3), else the scenario's ``[start] poses`` in turn, else random poses in
  its start regions with its minimum clearance, heading "random", "along_wall" (tangent to the
  nearest wall with it on the ``followed_wall`` side: uci_room starts clockwise) or fixed.
* ``sense() -> (N, n_outputs)`` float64: the sensor's readings (N, n_beams); with
  ``colours=True`` then the beams' colour ids as floats; with ``light=True`` then the light
  intensity Σ I / d² at the robot centre. Also sets ``colours``.
* ``light() -> (N,)``: the light intensity alone.
* ``step(commands (N, 2))``: movers advance to t + dt; commands are clipped to ±v_max, ±omega_max,
  get multiplicative actuator noise, and move each robot along its exact arc under the collision
  rule; contact counters update; ``time`` += dt. ``step_wheels(wheels (N, 2))`` takes
  (left, right) wheel speeds in m/s instead.
* ``run(controller, n_steps, record=True, record_readings=False, record_movers=False) -> RunLog``:
  n_steps times ``readings = sense(); commands = controller(readings); step(commands)``, from the
  current state. Controllers that want ranges and colours separately get them by slicing.

:class:`RunLog` (dataclass): row k is time t_k. ``t`` (T,), ``poses`` (T, N, 3) before step k,
``commands`` (T, N, 2) the controller's output for ``readings`` (T, N, n_outputs) sensed there
(None unless ``record_readings``), ``contact`` (T, N) bool (in contact during the step that ended
at t_k), ``movers`` (T, W, K, 2) or None, ``final_poses`` (N, 3) after the last step,
``contact_events`` / ``contact_steps`` (N,) totals since reset, ``scan`` (the sensor's
:class:`ScanGeometry`), ``scenario`` (name), ``dt``, ``shared_world``, ``lap_centre``;
``laps() -> (N,)`` signed laps round ``lap_centre`` (anticlockwise positive: clockwise wall
following gives negative numbers). ``record=False`` leaves the T-arrays empty (T = 0).

Sensors (``pipeline/sim/sensors.py``)
-------------------------------------
* ``SonarRing(ring_radius=0.29, cone_deg=15.0, rays_per_cone=3, range_max=5.0, noise_std=0.0,
  n_beams=24, dropout=0.0)``: the UCI SCITOS G5 ring. Column i-1 is sonar S_i, pointing
  (i − 13)·15° from the heading: S13 ahead, S19 left, S7 right, S1 behind. Reading = nearest
  echo over the cone's rays (at the centres of 3 equal sub-cones), measured from the ring; no
  echo reads 5.0; Gaussian noise on echoes, clipped to [0, 5]; ``dropout`` = chance an echo is
  lost (reads 5.0; the real UCI log has ~14% no-echo readings).
* ``Laser(angle_min, angle_increment, n_beams, range_min, range_max, no_return="inf",
  too_close="-inf", noise_std=0.0, mount_x=0.0, dropout=0.0)``: beam k at angle_min +
  k·angle_increment; no return → "inf" | "nan" | "zero" | "max"; nearer than range_min →
  "-inf" | "zero" | "nan"; a dropped beam reads as no return.
  ``hokuyo_240(**overrides)``: 683 beams of 2π/1024 (±119.88°), 0.02–4.0 m, REP 117 (+inf,
  -inf). ``lds_360(**overrides)``: 360 beams at 1° from 0°, 0.12–3.5 m, invalid = 0.0 as the
  LDS-01 driver publishes it (pass ``no_return="inf", too_close="-inf"`` for REP 117 readings).
* ``IRRing(body_radius=0.085036758, range_max=0.1, noise_level=0.0, n_beams=24,
  start_deg=7.5)``: ARGoS foot-bot proximity: sensor k at 7.5° + 15°·k; d from the body
  surface; 1.0 for d < 0.009889556, else 0.0100527 / (d + 0.000163144), 0 beyond 0.1 m; noise
  uniform ±noise_level, clipped to [0, 1].
* Every sensor has ``n_beams``, ``beam_angles``, ``readings(ranges, eps=None, u=None)`` and
  ``scan``: a :class:`ScanGeometry` (kind, n_beams, angle_min, angle_max, angle_increment,
  range_min, range_max, origin_radius, mount_x) for writing a ROS LaserScan. For the rings,
  ``origin_radius`` is the ring radius the ranges are measured from. The sonar ring as a scan:
  angle_min = -π, angle_increment = π/12 (15°), 24 beams, range 0–5 m.
* ``light_intensity(points (N, 2), lights (L, 3), occluders=None) -> (N,)``.

Robots (``pipeline/sim/robot.py``): ``DiffDrive(radius=0.29, wheel_base=0.5, v_max=1.0,
omega_max=3.0, noise_v=0.0, noise_omega=0.0, colour="black")``; ``SCITOS_G5`` (radius 0.29,
wheel base 0.45, 1.0 m/s, 2.0 rad/s), ``FOOTBOT`` (radius 0.085036758, wheel base 0.14);
``wheels_to_twist(wheels, wheel_base)``, ``twist_to_wheels(twists, wheel_base)``,
``integrate_arc(poses, twists, dt)``, ``wrap_angle(a)``.

Scenarios (``pipeline/sim/scenario.py``, files in ``pipeline/sim/scenarios/``): ``load_scenario
(name_or_path) -> Scenario``, ``list_scenarios()``, ``ScenarioError`` (names file, table, key).
``Scenario(name, scene, start=..., movers=(), lights=(L, 3), lap_centre=None,
followed_wall="none", description="", source=None, solids=(), route=None)``; its ``scene`` is a
:class:`Scene` (segments (M, 4), segment_colours, circles (K, 3), circle_colours). Shipped:
uci_room, second_room, arena_box, arena_clutter, corridor_people, avoid_boxes, corners,
two_boxes, corner_room,
red_green_boxes. The file format is in :mod:`pipeline.sim.scenario`.

People (``pipeline/sim/movers.py``): a scenario's ``people = "non_reactive"`` (default:
scripted walkers who do not look) or ``"reactive"`` (social forces, ``pipeline/sim/
social_force.py``: ``social_force_step(pos, vel, desired, radii, robots, robot_radius, walls,
params, dt)``, people steer round robots, each other and walls towards their waypoints).
:meth:`MoverState.advance` takes the robot centres (W, R, 2) of every world.

Followed walls and rooms: ``pipeline/sim/contour.py`` (``followed_contour(scenario,
robot_radius, band)``: the followed wall's contour, mid-band line and lap gates, or a
scenario's ``route``), ``pipeline/sim/rooms.py`` (``generate_room(seed)``, ``room:<seed>`` and
``rooms:<first seed>:<count>`` names, rooms side by side for one batch), ``pipeline/sim/
dagger.py`` (the UCI rule's labels for visited ring readings).

Colours: ``COLOURS`` (names in id order) and ``COLOUR_IDS`` (name → id); -1 (``NO_HIT``) = no hit.

Geometry (``pipeline/sim/geometry.py``, compiled twins in ``pipeline/sim/kernels.py``):
``cast_rays_numpy(origins, directions, scene, max_range)`` / ``kernels.cast_rays(...)`` ->
(range (...,), colour (...,)); ``point_clearance_numpy(points, scene)`` /
``kernels.point_clearance(...)`` -> (distance (P,), normal (P, 2)); ``winding_laps(xy,
centre)`` in ``pipeline/sim/world.py``.
"""

from pipeline.sim.batch import BatchSim, RunLog
from pipeline.sim.geometry import COLOUR_IDS, COLOURS, NO_HIT, Scene
from pipeline.sim.robot import FOOTBOT, SCITOS_G5, DiffDrive, twist_to_wheels, wheels_to_twist
from pipeline.sim.scenario import Scenario, ScenarioError, list_scenarios, load_scenario
from pipeline.sim.sensors import (
    IRRing,
    Laser,
    ScanGeometry,
    SonarRing,
    hokuyo_240,
    lds_360,
    light_intensity,
)
from pipeline.sim.world import winding_laps

__all__ = [
    "COLOURS", "COLOUR_IDS", "FOOTBOT", "NO_HIT", "SCITOS_G5", "BatchSim", "DiffDrive", "IRRing",
    "Laser", "RunLog", "ScanGeometry", "Scenario", "ScenarioError", "Scene", "SonarRing",
    "hokuyo_240", "lds_360", "light_intensity", "list_scenarios", "load_scenario",
    "twist_to_wheels", "wheels_to_twist", "winding_laps",
]
