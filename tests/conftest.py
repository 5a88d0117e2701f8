"""Shared fixtures: the real UCI logs, ingested once per test session."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from pipeline.graph import Graph
from stages import coarse_code, ingest_uci

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo_graph() -> Graph:
    return Graph(ROOT / "params.toml")


@pytest.fixture(scope="session")
def uci_inputs(repo_graph: Graph) -> dict:
    """What the validate stage reads: the ingested tables and the coarse-coding check."""
    logs = {name: repo_graph.path(name) for name in ingest_uci.STAGE.inputs}
    tables = ingest_uci.run(logs, repo_graph.params["ingest_uci"])
    coarse = coarse_code.run(tables, repo_graph.params["coarse_code"])
    return {**tables, **coarse}


@pytest.fixture(scope="session")
def danger_graph(tmp_path_factory) -> Graph:
    """The real graph with build/ and reports/ under a temporary folder (logs stay the repo's),
    with the danger stages run: import_logs -> ingest_mcap -> label_danger -> fit_danger."""
    root = tmp_path_factory.mktemp("danger_project")
    text = (ROOT / "params.toml").read_text()
    for old, new in (('"logs/', f'"{ROOT.as_posix()}/logs/'),
                     ('"build/', f'"{root.as_posix()}/build/'),
                     ('"reports/', f'"{root.as_posix()}/reports/')):
        text = text.replace(old, new)
    params = root / "params.toml"
    params.write_text(text)
    graph = Graph(params, root=root)
    graph.run(["fit_danger"])
    return graph


@pytest.fixture(scope="session")
def real_scans() -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """The bundled leg_tracker log's scans (1265 x 512), decoded by mcap_ros2 (the reference
    decoder, not the project's), and (angle_min, angle_increment, range_min, range_max)."""
    path = ROOT / "logs" / "mcap" / "leg_tracker_demo_stationary.mcap"
    rows, meta = [], None
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, _channel, _message, msg in reader.iter_decoded_messages(topics=["/scan"]):
            rows.append(np.asarray(msg.ranges, dtype=np.float32))
            meta = (msg.angle_min, msg.angle_increment, msg.range_min, msg.range_max)
    return np.stack(rows), meta
