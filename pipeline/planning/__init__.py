"""Wayfinding (issue 15): plan a path on an occupancy grid, follow it, avoid what is in the way.

* :mod:`grid` — an occupancy grid rasterised from a scenario's geometry, inflated by the robot
  radius (the scan-built grid of ``pipeline/features/occupancy.py``, issue 8, can replace it:
  the planner needs only ``occupied``, ``origin`` and ``resolution``);
* :mod:`astar` — A* on that grid (8-connected, no corner cutting, a clearance cost);
* :mod:`pure_pursuit` — pure-pursuit path following, batched over robots;
* :mod:`encounters` — corridor lanes with static obstacles and approaching people (training
  data, the live test, the avoidance environment);
* :mod:`avoid_env` — the Gymnasium environment around the batched simulator;
* :mod:`wayfinder` — the loop: follow, avoid with the learned policy, replan.
"""
