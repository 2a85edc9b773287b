"""Per-case figures in the paper's style: desired dashed, actual solid; force and position vs time."""

from __future__ import annotations

import io
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from baselines.io import atomic_write_bytes  # noqa: E402


def plot_case(path, title: str, log: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    t = log["t"]
    names = meta["axis_names"]
    fa, pa = meta["force_axis"], meta["trajectory_axis"]
    delta = np.asarray(meta["delta"])
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.0), sharex=True)
    ax = axes[0]
    ax.plot(t, log["f"][:, fa], "b-", lw=1.2, label="actual")
    ax.plot(t, log["f_des"][:, fa], "k--", lw=1.2, label="desired")
    ax.set_ylabel(f"F_{names[fa]} (N)")
    ax.legend(loc="best", fontsize=8)
    ax = axes[1]
    ax.plot(t, log["x"][:, pa], "b-", lw=1.2, label="actual")
    ax.plot(t, log["x_des"][:, pa], "k--", lw=1.2, label="desired")
    ax.set_ylabel(f"{names[pa]} (m)")
    ax.legend(loc="best", fontsize=8)
    ax = axes[2]
    for i, name in enumerate(names):
        if delta[i]:
            ax.semilogy(t, np.abs(log["X_e"][:, i]) + 1e-12, lw=1.0, label=f"|{name}_e|")
    ax.set_ylabel("position errors")
    ax.set_xlabel("t (s)")
    ax.set_ylim(1e-7, None)
    ax.legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
