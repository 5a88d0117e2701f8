"""Default rerun blueprints, one per kind of recording, sent with the recording.

The monitoring layout: the map and the robot-frame view side by side, the point of view below,
the safety-state timeline, the time series and the text log at the bottom.
"""

from __future__ import annotations

from typing import Any


def log_blueprint(log: Any, has_grid: bool, has_pov: bool) -> Any:
    """The layout of one log's recording (``log``: a ScanLog)."""
    import rerun.blueprint as rrb

    top = []
    if log.has_poses or log.scene is not None:
        top.append(rrb.Spatial2DView(origin="world", name="map" + (" (occupancy grid from "
                                     "logged poses)" if has_grid else "")))
    top.append(rrb.Spatial2DView(origin="ego", name="robot frame"))
    rows: list = [rrb.Horizontal(*top)]
    shares = [4]
    if has_pov:
        rows.append(rrb.Spatial2DView(origin="pov", name="point of view (danger band below)"))
        shares.append(2)
    if log.predicted:  # each command beside the models' one-step outputs of it
        series = [rrb.TimeSeriesView(origin=f"commands/{c}", name=f"{label}: commanded and "
                                     "models") for c, label in (("v", "v"), ("omega", "ω"))
                  if getattr(log, c) is not None or any(k.startswith(f"{c}/")
                                                        for k in log.predicted)]
    else:
        series = [rrb.TimeSeriesView(origin="commands", name="v and ω")] if (
            log.v is not None or log.omega is not None) else []
    if log.series:
        series.append(rrb.TimeSeriesView(origin="series", name="model outputs"))
    if log.route is not None and log.has_poses:
        series.append(rrb.TimeSeriesView(origin="route", name="distance to the route"))
    states = [rrb.StateTimelineView(origin="state", name="safety state")]
    if log.actions:
        states.append(rrb.StateTimelineView(origin="action", name="action taken and models"))
    rows.append(rrb.Horizontal(*states,
                               *series, rrb.TextLogView(origin="events", name="events"),
                               rrb.TextDocumentView(origin="notes", name="notes")))
    shares.append(2)
    return rrb.Blueprint(rrb.Vertical(*rows, row_shares=shares), collapse_panels=True)


def overview_blueprint() -> Any:
    """The closed-loop overview: every run of one controller in one scenario."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(rrb.Horizontal(rrb.Spatial2DView(origin="world", name="all runs"),
                                        rrb.TextDocumentView(origin="notes", name="notes"),
                                        column_shares=[4, 1]), collapse_panels=True)
