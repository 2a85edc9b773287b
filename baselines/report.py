"""results.json and results.md: our error functions beside the paper's, and the HC/TT ratios."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from baselines.io import atomic_write_json, atomic_write_text


def _fmt(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf"
        if v == 0:
            return "0"
        return f"{v:.4g}"
    return str(v)


def ratio(a: float | None, b: float | None) -> float | None:
    if a is None or b is None:
        return None
    if b == 0:
        return math.inf if a > 0 else math.nan
    return a / b


def compared_metrics(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Metric names that some case has a paper number for, in first-seen order."""
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r.get("paper", {}) if k not in keys]
    return keys


def pair_rows(rows: Sequence[dict[str, Any]], pairs: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    """HC/TT ratio of every compared metric, ours and the paper's, and whether they agree."""
    by_case = {r["case"]: r for r in rows}
    out = []
    for hc, tt in pairs:
        if hc not in by_case or tt not in by_case:
            continue
        a, b = by_case[hc], by_case[tt]
        entry: dict[str, Any] = {"hc": hc, "tt": tt, "metrics": {}}
        for key in compared_metrics([a, b]):
            r_ours = ratio(a.get(key), b.get(key))
            r_paper = ratio(a["paper"].get(key), b["paper"].get(key))
            agrees = None
            if r_ours is not None and r_paper is not None and not (math.isnan(r_ours) or math.isnan(r_paper)):
                agrees = (r_ours > 1) == (r_paper > 1)
            entry["metrics"][key] = {"ours": r_ours, "paper": r_paper, "agrees": agrees}
        out.append(entry)
    return out


def write_reports(out_dir, suite_name: str, rows: list[dict[str, Any]], pairs: Sequence[tuple[str, str]],
                  extra: dict[str, Any] | None = None) -> None:
    ratios = pair_rows(rows, pairs)
    extra = dict(extra or {})
    sections = extra.pop("markdown_sections", {})
    atomic_write_json(f"{out_dir}/results.json", {"suite": suite_name, "rows": rows, "ratios": ratios, **extra})
    atomic_write_text(f"{out_dir}/results.md", markdown(suite_name, rows, ratios, sections))


def markdown(suite_name: str, rows: Sequence[dict[str, Any]], ratios: Sequence[dict[str, Any]],
             sections: dict[str, str] | None = None) -> str:
    keys = compared_metrics(rows)
    lines = [f"# Suite `{suite_name}`", "",
             "Error functions as in the paper: `force_sum` = `E_F = sum_k ||(I-S) F_e||`, `position_sum` = "
             "`E_X = sum_k ||S X_e||` over the episode at the 1 kHz control rate (N, m and rad); `_x`, `_y` ... "
             "suffixes are per-axis sums. The paper's sample rate is unknown, so compare ratios and orderings; "
             "the integrals are rate-independent.", ""]
    head = ["case", "controller", "source"]
    for k in keys:
        head += [f"{k} ours", f"{k} paper"]
    head += ["∫‖F_e‖dt (N s)", "∫‖X_e‖dt (m s)", "mean F [2,12] s (N)", "contact held t>1 s", "diverged"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["case"], r["controller"], r["source"]]
        for k in keys:
            cells += [r.get(k), r["paper"].get(k)]
        cells += [r["force_integral"], r["position_integral"], r["mean_force_2_12"], r["contact_held_after_1s"],
                  r["diverged"]]
        lines.append("| " + " | ".join(_fmt(v) for v in cells) + " |")
    if ratios:
        lines += ["", "## HC / TT ratios (ours vs the paper's)", ""]
        head = ["HC case", "TT case"]
        for k in keys:
            head += [f"{k} ours", f"{k} paper", "agrees"]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for p in ratios:
            cells = [p["hc"], p["tt"]]
            for k in keys:
                m = p["metrics"].get(k, {})
                cells += [m.get("ours"), m.get("paper"), m.get("agrees")]
            lines.append("| " + " | ".join(_fmt(v) for v in cells) + " |")
        lines += ["", "`agrees`: both ratios on the same side of 1 (the same controller has the smaller error)."]
    for title, table in (sections or {}).items():
        lines += ["", f"## {title}", "", table]
    lines += ["", "Per-case descriptions:", ""]
    lines += [f"- **{r['case']}** ({r['source']}): {r['description']}" for r in rows]
    return "\n".join(lines) + "\n"
