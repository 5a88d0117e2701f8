"""Box plots of a Boolean-network sweep (matplotlib PNG bytes), as the thesis shows them:
per process, one box per bias; the recorded champion fitness beside the re-measured one."""

from __future__ import annotations

import io
from collections import defaultdict


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=90, bbox_inches="tight")
    return buffer.getvalue()


def box_plots(robots: list[dict], value: str, title: str) -> bytes:
    """One panel per process, boxes per bias, for ``value`` in final|best|recorded|remeasured."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pick = {"final": lambda r: r["fitness"][-1], "best": lambda r: max(r["fitness"]),
            "recorded": lambda r: r["champion_fitness"][-1],
            "remeasured": lambda r: r["remeasured"]}
    data: dict[str, dict[float, list[float]]] = defaultdict(lambda: defaultdict(list))
    for r in robots:
        data[r["process"]][r["bias"]].append(pick[value](r))
    processes = list(dict.fromkeys(r["process"] for r in robots))
    fig, axes = plt.subplots(1, len(processes), figsize=(2.6 * len(processes), 3.0), sharey=True,
                             squeeze=False)
    for ax, process in zip(axes[0], processes, strict=True):
        biases = sorted(data[process])
        ax.boxplot([data[process][b] for b in biases], tick_labels=[f"{b:g}" for b in biases])
        ax.set_title(process.replace("_", " "), fontsize=9)
        ax.set_xlabel("bias p")
        ax.set_ylim(-0.02, 1.02)
    axes[0][0].set_ylabel(f"{value} fitness")
    fig.suptitle(title, fontsize=10, y=1.04)  # above the panel titles
    out = _png(fig)
    plt.close(fig)
    return out


def size_growth(size_growth: dict[str, list[float]]) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.5, 3.0))
    for name, sizes in size_growth.items():
        ax.plot(range(1, len(sizes) + 1), sizes, label=name.replace("_", " "))
    ax.set_xlabel("test")
    ax.set_ylabel("median champion nodes")
    ax.set_title("incremental process: network size", fontsize=10)
    ax.legend(fontsize=8)
    out = _png(fig)
    plt.close(fig)
    return out


def sweep_figures(summary: dict, robots: list[dict]) -> dict[str, bytes]:
    files = {}
    for reeval in sorted({r["reevaluate"] for r in robots}):
        rows = [r for r in robots if r["reevaluate"] == reeval]
        tag = f"reeval{reeval:g}"
        for value in ("final", "best", "recorded", "remeasured"):
            files[f"{value}_{tag}.png"] = box_plots(
                rows, value, f"{value} fitness, champion re-evaluation p = {reeval:g}")
    if summary["size_growth_median"]:
        files["size_growth.png"] = size_growth(summary["size_growth_median"])
    return files
