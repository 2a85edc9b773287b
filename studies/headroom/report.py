"""The headroom map's files: the cells' JSON, the map, its table and figure, the agent column."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import ConfigError
from studies.headroom.cells import LAW_SHORT

MAP_FIELDS = ("robot", "family", "best_constant", "oracle_constant", "oracle_schedule", "floor", "headroom", "agent")


# ------------------------------------------------------------------ files: cells, map, table, figure
def cell_path(out: Path, robot: str, family: str) -> Path:
    return out / "cells" / f"{robot}-{family}.json"


def map_row(doc: Mapping[str, Any]) -> dict[str, Any]:
    keys = (*MAP_FIELDS, "best_constant_law", "best_constant_std", "best_constant_first", "floor_first",
            "headroom_above_floor", "oracle_constant_gap", "agent_first", "first", "n_heldout")
    row = {k: doc.get(k) for k in keys}
    laws = doc.get("laws", {})
    row["laws"] = {law: {"heldout_mean": d.get("heldout_mean"), "heldout_std": d.get("heldout_std"),
                         "edge": d.get("edge"), "episodes": d.get("episodes"),
                         "restart_spread": (d.get("attempts") or [{}])[-1].get("restart_spread")}
                   for law, d in laws.items()}
    return row


def read_cells(out: Path) -> list[dict[str, Any]]:
    docs = []
    for p in sorted((out / "cells").glob("*.json")):
        try:
            docs.append(json.loads(p.read_text()))
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{p}: not a readable cell file ({exc})") from None
    return docs


def write_map(out: Path) -> list[dict[str, Any]]:
    """``headroom.json`` from the cell files, then the table and figure."""
    from baselines.io import atomic_write_json

    rows = [map_row(d) for d in read_cells(out)]
    atomic_write_json(out / "headroom.json", rows)
    write_report(out, rows)
    return rows


def fmt(v: Any, pct: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{100 * v:+.1f} %" if pct else f"{v:.4g}"


def table_markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    lines = ["# Headroom map", "",
             "Held-out mean cost (-return). best constant: one gain vector per law tuned on training scenarios "
             "(law in brackets; mean over all held-out scenarios, then over the oracles' first N); oracles and "
             "floor: means over the first N scenarios. headroom = (best constant - oracle schedule) / best "
             "constant on those N; above floor: divided by (best constant - floor). agent: a scheduling agent's "
             "held-out mean (first N in brackets). Written by tt-headroom (studies/headroom/).", "",
             "| robot | family | best constant | best constant (first N) | oracle constant | oracle schedule | "
             "floor | headroom | above floor | agent | N |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        agent = "-" if r.get("agent") is None else f"{fmt(r['agent'])} ({fmt(r.get('agent_first'))})"
        floor = r.get("floor_first") if r.get("floor_first") is not None else r["floor"]
        lines.append(f"| {r['robot']} | {r['family']} | {fmt(r['best_constant'])} "
                     f"({LAW_SHORT.get(r.get('best_constant_law'), '?')}) | {fmt(r.get('best_constant_first'))} | "
                     f"{fmt(r['oracle_constant'])} | {fmt(r['oracle_schedule'])} | {fmt(floor)} | "
                     f"{fmt(r['headroom'], True)} | {fmt(r.get('headroom_above_floor'), True)} | {agent} | "
                     f"{r.get('first', '-')} |")
    edges = [f"{r['robot']}-{r['family']} {LAW_SHORT.get(law, law)}: {d['edge']}" for r in rows
             for law, d in (r.get("laws") or {}).items() if d.get("edge")]
    lines += ["", "Gains whose best constant stayed on the edge of the search box: " + ("; ".join(edges) or "none"), ""]
    return "\n".join(lines)


def plot_map(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from baselines.io import atomic_write_bytes

    series = [("best constant", "best_constant_first", "tab:green"), ("oracle constant", "oracle_constant", "tab:blue"),
              ("oracle schedule", "oracle_schedule", "tab:purple"), ("floor", "floor_first", "0.5"),
              ("agent", "agent_first", "tab:red")]
    series = [s for s in series if any(r.get(s[1]) is not None for r in rows)]
    n, k = len(rows), max(1, len(series))
    fig, ax = plt.subplots(figsize=(min(16.0, max(6.0, 0.9 * n * k / 3 + 3.0)), 4.5))
    x = np.arange(n)
    width = 0.8 / k
    for j, (label, key, colour) in enumerate(series):
        vals = np.array([np.nan if r.get(key) is None else float(r[key]) for r in rows])
        ax.bar(x + (j - (k - 1) / 2) * width, vals, width, color=colour, label=label)
    vals = np.array([float(r[s[1]]) for r in rows for s in series if r.get(s[1]) is not None])
    pos = vals[np.isfinite(vals) & (vals > 0)]
    if pos.size and pos.max() / pos.min() > 30.0:
        ax.set_yscale("log")
    elif pos.size:
        ax.set_ylim(0.0, 1.2 * float(pos.max()))  # room for the legend above the bars
    ax.set_xticks(x)
    ax.set_xticklabels([f"{r['robot']}\n{r['family']}" for r in rows], fontsize=8)
    ax.set_ylabel("held-out mean cost, first N scenarios")
    ax.set_title("Headroom map: best constant gains vs oracles and floor", fontsize=10)
    ax.legend(fontsize=8, ncol=min(k, 5))
    ax.grid(True, axis="y", which="both", alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def write_report(out: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    from baselines.io import atomic_write_text

    atomic_write_text(out / "headroom.md", table_markdown(rows))
    if rows:
        plot_map(out / "headroom.png", rows)


def report(out: Path) -> list[dict[str, Any]]:
    """Table and figure from ``headroom.json`` alone (no simulation, no cell files needed)."""
    path = out / "headroom.json"
    try:
        rows = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"{path}: cannot read the headroom map ({exc}); run tt-headroom run first") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and all(f in r for f in MAP_FIELDS) for r in rows):
        raise ConfigError(f"{path}: must be a list of rows with the fields {list(MAP_FIELDS)}")
    write_report(out, rows)
    return rows


def fill_agent(out: Path, robot: str, family: str, results: Path, method: str) -> dict[str, Any]:
    """Put a ``tt-eval --suite heldout-...`` result's method into a cell (its held-out mean, and the mean over
    the oracles' first N scenarios), then rewrite the map."""
    from baselines.io import atomic_write_json

    cp = cell_path(out, robot, family)
    if not cp.is_file():
        raise ConfigError(f"no cell {robot}-{family} in {out / 'cells'}: run tt-headroom run for it first")
    doc = json.loads(cp.read_text())
    try:
        res = json.loads(Path(results).read_text())
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--results {results}: cannot read ({exc})") from None
    rows = [r for r in res.get("rows", []) if r.get("method") == method]
    if not rows:
        methods = sorted({r.get("method") for r in res.get("rows", [])})
        raise ConfigError(f"--method={method!r} is not in {results}; its methods: {methods}")
    by_name = {r["scenario"]: float(r["cost"]) for r in rows}
    want = [s["name"] for s in doc["scenarios"]]
    missing = [n for n in want if n not in by_name]
    if missing:
        raise ConfigError(f"{results} lacks the cell's scenarios {missing} (is it the held-out set "
                          f"{doc['heldout']!r}?)")
    doc["agent"] = float(np.mean(list(by_name.values())))
    doc["agent_first"] = float(np.mean([by_name[n] for n in want]))
    doc["agent_source"] = {"results": str(results), "method": method, "n_scenarios": len(by_name)}
    atomic_write_json(cp, doc)
    write_map(out)
    return doc


