"""Report figures, rendered to PNG bytes (matplotlib without a screen)."""

from __future__ import annotations

import io
import textwrap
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
    models = list(dict.fromkeys(m for c in configs for m in accuracy[c]))
    fig, axes = plt.subplots(1, len(configs), figsize=(4.6 * len(configs) + 2, 0.45 * len(models)
                                                       + 1.5), sharey=True)
    axes = np.atleast_1d(axes)
    width = 0.8 / len(protocols)
    y = np.arange(len(models))
    for ax, config in zip(axes, configs, strict=True):
        for k, protocol in enumerate(protocols):
            values = [accuracy[config].get(m, {}).get(protocol, np.nan) for m in models]
            ax.barh(y + k * width, values, height=width, label=protocol)
        ax.set_xlim(0, 1)
        ax.grid(axis="x", lw=0.4, alpha=0.6)
        ax.set_title(f"{config} sensors")
        ax.set_xlabel("accuracy")
    axes[0].set_yticks(y + width * (len(protocols) - 1) / 2, [labels.get(m, m) for m in models],
                       fontsize=8)
    axes[0].invert_yaxis()
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper center", ncol=len(protocols),
               fontsize=8, bbox_to_anchor=(0.5, 1.04))
    return _png(fig)


def confusion_grid(
    matrices: Mapping[str, Sequence[Sequence[int]]], class_names: Sequence[str],
    labels: Mapping[str, str], title: str,
) -> bytes:
    """Row-normalised confusion matrices (truth rows, prediction columns), one per model."""
    names = list(matrices)
    cols = 4
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.9 * cols, 3.9 * rows), squeeze=False)
    fig.subplots_adjust(hspace=0.75, wspace=0.7)
    short = [c.replace("-Turn", "").replace("Move-", "").replace("_", " ") for c in class_names]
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
        ax.set_title(textwrap.fill(labels.get(name, name), 32), fontsize=8)
        ax.set_ylabel("truth", fontsize=7)
        ax.set_xlabel("predicted", fontsize=7)
    fig.suptitle(title)
    return _png(fig)


def network_graph(edges: Sequence[Sequence[str]], nodes: Sequence[str],
                  cpt_sizes: Mapping[str, int], target: str, title: str) -> bytes:
    """The learned network, each node labelled with its number of free CPT parameters."""
    graph = nx.DiGraph()
    graph.add_nodes_from(nodes)
    graph.add_edges_from(tuple(e) for e in edges)
    # A circle keeps every edge a visible chord between two nodes (a centred target hid edges
    # that passed behind it); curved edges keep opposite directions apart.
    position = nx.circular_layout(graph)
    fig, ax = plt.subplots(figsize=(5.5, 4.8))
    colours = ["#f4a261" if n == target else "#a8dadc" for n in graph.nodes]
    nx.draw_networkx_nodes(graph, position, ax=ax, node_color=colours, node_size=2400)
    nx.draw_networkx_labels(graph, position, ax=ax, font_size=7,
                            labels={n: f"{n}\n({cpt_sizes.get(n, 0)} params)" for n in graph.nodes})
    nx.draw_networkx_edges(graph, position, ax=ax, node_size=2400, arrowsize=16,
                           connectionstyle="arc3,rad=0.12")
    ax.margins(0.18)
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    return _png(fig)


def trajectories(segments: np.ndarray, circles: np.ndarray, paths: Sequence[np.ndarray],
                 success: Sequence[bool], title: str) -> bytes:
    """Every run's path over the map: green for successful runs, red for failed ones."""
    fig, ax = plt.subplots(figsize=(6.5, 5))
    for ax_, ay, bx, by in np.asarray(segments).reshape(-1, 4):
        ax.plot([ax_, bx], [ay, by], color="black", lw=1.5)
    for cx, cy, r in np.asarray(circles).reshape(-1, 3):
        ax.add_patch(plt.Circle((cx, cy), r, color="grey", alpha=0.6))
    for path, ok in zip(paths, success, strict=False):
        ax.plot(path[:, 0], path[:, 1], lw=0.5, alpha=0.45, color="tab:green" if ok else "tab:red")
        ax.plot(path[0, 0], path[0, 1], "o", ms=2.5, color="tab:blue")
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return _png(fig)


def agreement_over_time(series: Mapping[str, tuple[np.ndarray, np.ndarray]], window_s: float,
                        title: str) -> bytes:
    """Rolling share of samples where a model's action equals the logged one, per model."""
    fig, ax = plt.subplots(figsize=(9, 3.2))
    for name, (t, agree) in series.items():
        dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
        width = max(1, int(round(window_s / dt)))
        rolling = np.convolve(agree.astype(float), np.ones(width) / width, mode="same")
        ax.plot(t, rolling, lw=0.8, label=f"{name} ({100 * agree.mean():.1f} % overall)")
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("time in log (s)")
    ax.set_ylabel(f"agreement ({window_s:g} s window)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    return _png(fig)
