"""The camera part of the wayfinding page: camera against laser against their fusions.

``camera_section(camera) -> (html, numbers)`` from the ``wayfinding_camera`` artifact; the
numbers (per-state recall, accuracy) go to metrics.json under ``camera/...``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pipeline.viz.report import details, note, pct, table

STATES = ("in_view_safe", "avoidance_needed", "dangerous", "terminal")
ROWS = (("laser", "laser tree"), ("camera", "camera (image only)"),
        ("average", "laser + camera: average"), ("weighted", "laser + camera: accuracy weights"),
        ("stacked", "laser + camera: stacked"),
        ("camera_depth", "camera + per-column depth (a depth camera)"),
        ("camera_random_split", "camera (image only), random folds: the study's protocol"),
        ("view_state", "no model: exact nearest distance within the camera's 54°"))


def camera_numbers(camera: Mapping[str, Any]) -> dict[str, float | None]:
    """Per method: the scan state's accuracy and recall of the unsafe states (the per-side
    tables stay on the page)."""
    numbers: dict[str, float | None] = {}
    for method, _ in ROWS:
        scan = camera["scan"][method]
        numbers[f"camera/{method}/accuracy"] = scan["accuracy"]
        for state in STATES[1:]:
            numbers[f"camera/{method}/{state}_recall"] = scan["recall"][state]
    return numbers


def _side_table(camera: Mapping[str, Any], side: str) -> str:
    header = ["model", "accuracy", *(f"{s}: recall / precision" for s in STATES)]
    rows = []
    for method, label in ROWS:
        s = camera["sides"][side][method]
        rows.append([label, pct(s["accuracy"]), *(f"{pct(s['recall'][k])} / "
                                                  f"{pct(s['precision'][k])}" for k in STATES)])
    support = camera["sides"][side]["laser"]["support"]
    return table(header, rows) + note("Scans per true state: " + ", ".join(
        f"{k} {support[k]}" for k in STATES) + ".")


def camera_section(camera: Mapping[str, Any]) -> tuple[str, dict[str, float | None]]:
    scan_rows = [[label, pct(camera["scan"][m]["accuracy"]),
                  *(pct(camera["scan"][m]["recall"][k]) for k in STATES)] for m, label in ROWS]
    w, h = camera["image"]
    html = "\n".join([
        "<h3>Camera models against the laser, and fused with it</h3>",
        table(["model", "accuracy", *(f"recall {s}" for s in STATES)], scan_rows),
        note(f"Scan state (the worse side) of {camera['n_rows']} scans (one step in "
             f"{camera['every']} of the classifier runs), GroupKFold by run: no "
             f"run in both training and test. The camera is the simulator's point-of-view "
             f"render, {w} x {h} pixels over {camera['fov_deg']:g}°, split into halves; per half "
             f"a random forest on {camera['n_image_features']} image features (pooled RGB "
             "pixels, the floor line per column strip, hue shares), nothing but the image: a "
             "real camera gives no per-column depth (that row is apart). Fusions per side of "
             "the laser tree and the camera forest: the mean of their probabilities, the mean "
             "weighted by their accuracy on inner folds by run, and a logistic-regression "
             "stacker trained on inner out-of-fold probabilities only. The study reported its "
             "camera models at 74 % and its laser models at 79-97 %, both on random splits; "
             "the random-folds row shows how much such a split flatters our camera model "
             "(neighbouring 0.1 s frames of one run on both sides). Why the fusions cannot "
             "beat the laser here: the danger state is defined from the laser scan, so its "
             "trees re-learn fixed thresholds; the camera sees 54° of the 180° the state "
             "reads (the last row: the state the thresholds give on the exact nearest "
             "distance in the camera's view, what a perfect 54° sensor would say), and in the "
             "simulator the "
             "laser has no failure for the camera to cover."
             + (f" The final models (every camera row) are stored in this artifact as JSON "
                f"tables (per side the laser tree, the image forest, the weights and the "
                f"stacker: pipeline/models/camera_danger.py); the closed loop's controller "
                f"learned_fused reads its side states from their {camera['models']['fusion']} "
                "fusion on the image rendered every step (full size only)."
                if camera.get("models") else "")),
        details("Per side: recall and precision of every state",
                "<h4>left half / left side</h4>" + _side_table(camera, "left")
                + "<h4>right half / right side</h4>" + _side_table(camera, "right")),
    ])
    return html, camera_numbers(camera)
