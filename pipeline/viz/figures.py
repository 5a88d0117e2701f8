"""Report figures, rendered to PNG bytes (matplotlib without a screen)."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")  # no display on CI machines; must precede pyplot
import matplotlib.pyplot as plt  # noqa: E402
import networkx as nx  # noqa: E402
import numpy as np  # noqa: E402


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    # Fixed metadata keeps the bytes identical run to run (the stage graph hashes outputs).
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def accuracy_bars(
    accuracy: Mapping[str, Mapping[str, Mapping[str, float]]],
    protocols: Sequence[str],
    labels: Mapping[str, str],
) -> bytes:
    """One panel per configuration: accuracy per model, a bar per protocol."""
    configs = list(accuracy)
    fig, axes = plt.subplots(1, len(configs), figsize=(5.2 * len(configs), 4.8), sharey=True)
    axes = np.atleast_1d(axes)
    width = 0.8 / len(protocols)
    for ax, config in zip(axes, configs, strict=True):
        models = list(accuracy[config])
        y = np.arange(len(models))
        for k, protocol in enumerate(protocols):
            values = [accuracy[config][m].get(protocol, np.nan) for m in models]
            ax.barh(y + k * width, values, height=width, label=protocol)
        ax.set_yticks(y + width * (len(protocols) - 1) / 2, [labels.get(m, m) for m in models],
                      fontsize=7)
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.axvline(1.0, color="grey", lw=0.5)
        ax.set_title(f"{config} sensors")
        ax.set_xlabel("accuracy")
    axes[0].legend(fontsize=7, loc="lower left")
    return _png(fig)


def confusion_grid(
    matrices: Mapping[str, Sequence[Sequence[int]]], class_names: Sequence[str],
    labels: Mapping[str, str], title: str,
) -> bytes:
    """Row-normalised confusion matrices (truth rows, prediction columns), one per model."""
    names = list(matrices)
    cols = 4
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 3.3 * rows), squeeze=False)
    short = [c.replace("-Turn", "").replace("Move-", "") for c in class_names]
    for ax in axes.flat[len(names):]:
        ax.axis("off")
    for ax, name in zip(axes.flat, names, strict=False):
        counts = np.asarray(matrices[name], dtype=float)
        share = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1)
        ax.imshow(share, vmin=0, vmax=1, cmap="Blues")
        for i in range(len(class_names)):
            for j in range(len(class_names)):
                ax.text(j, i, f"{int(counts[i, j])}", ha="center", va="center", fontsize=7,
                        color="white" if share[i, j] > 0.5 else "black")
        ax.set_xticks(range(len(short)), short, rotation=45, fontsize=7)
        ax.set_yticks(range(len(short)), short, fontsize=7)
        ax.set_title(labels.get(name, name), fontsize=8)
    fig.suptitle(title)
    return _png(fig)


def network_graph(edges: Sequence[Sequence[str]], nodes: Sequence[str],
                  cpt_sizes: Mapping[str, int], target: str, title: str) -> bytes:
    """The learned network, each node labelled with its number of free CPT parameters."""
    graph = nx.DiGraph()
    graph.add_nodes_from(nodes)
    graph.add_edges_from(tuple(e) for e in edges)
    position = nx.shell_layout(graph, [[target], [n for n in nodes if n != target]]) \
        if len(nodes) > 1 else {target: (0, 0)}
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    colours = ["#f4a261" if n == target else "#a8dadc" for n in graph.nodes]
    nx.draw_networkx(graph, position, ax=ax, node_color=colours, node_size=2200, arrowsize=18,
                     labels={n: f"{n}\n({cpt_sizes.get(n, 0)} params)" for n in graph.nodes},
                     font_size=7)
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    return _png(fig)
