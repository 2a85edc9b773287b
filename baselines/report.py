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


def pair_rows(rows: Sequence[dict[str, Any]], pairs: Sequence[tuple[str, str]]) -> list[dict[str, Any]]:
    by_case = {r["case"]: r for r in rows}
    out = []
    for hc, tt in pairs:
        if hc not in by_case or tt not in by_case:
            continue
        a, b = by_case[hc], by_case[tt]
        entry: dict[str, Any] = {"hc": hc, "tt": tt}
        for label, ours, paper in (("force", "force_sum", "paper_force"),
                                   ("position", "position_sum", "paper_position")):
            r_ours, r_paper = ratio(a[ours], b[ours]), ratio(a[paper], b[paper])
            entry[f"{label}_ratio"] = r_ours
            entry[f"{label}_ratio_paper"] = r_paper
            entry[f"{label}_agrees"] = (None if r_ours is None or r_paper is None or math.isnan(r_ours)
                                        else (r_ours > 1) == (r_paper > 1))
        out.append(entry)
    return out


def write_reports(out_dir, suite_name: str, rows: list[dict[str, Any]], pairs: Sequence[tuple[str, str]],
                  extra: dict[str, Any] | None = None) -> None:
    ratios = pair_rows(rows, pairs)
    atomic_write_json(f"{out_dir}/results.json",
                      {"suite": suite_name, "rows": rows, "ratios": ratios, **(extra or {})})
    atomic_write_text(f"{out_dir}/results.md", markdown(suite_name, rows, ratios, extra))


def markdown(suite_name: str, rows: Sequence[dict[str, Any]], ratios: Sequence[dict[str, Any]],
             extra: dict[str, Any] | None = None) -> str:
    lines = [f"# Suite `{suite_name}`", "",
             "Error functions as in the paper: `E_F = sum_k ||(I-S) F_e||`, `E_X = sum_k ||S X_e||` over the "
             "episode at the 1 kHz control rate (N, m and rad). The paper's sample rate is unknown, so compare "
             "ratios and orderings; the integrals are rate-independent.", "",
             "| case | controller | source | E_F ours | E_F paper | E_X ours | E_X paper | ∫‖F_e‖dt (N s) "
             "| ∫‖X_e‖dt (m s) | mean F [2,12] s (N) | contact held t>1 s | diverged |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(v) for v in (
            r["case"], r["controller"], r["source"], r["force_sum"], r["paper_force"], r["position_sum"],
            r["paper_position"], r["force_integral"], r["position_integral"], r["mean_force_2_12"],
            r["contact_held_after_1s"], r["diverged"])) + " |")
    if ratios:
        lines += ["", "## HC / TT ratios (ours vs the paper's)", "",
                  "| HC case | TT case | E_F HC/TT ours | E_F HC/TT paper | agrees | E_X HC/TT ours "
                  "| E_X HC/TT paper | agrees |", "|---|---|---|---|---|---|---|---|"]
        for p in ratios:
            lines.append("| " + " | ".join(_fmt(v) for v in (
                p["hc"], p["tt"], p["force_ratio"], p["force_ratio_paper"], p["force_agrees"],
                p["position_ratio"], p["position_ratio_paper"], p["position_agrees"])) + " |")
        lines += ["", "`agrees`: both ratios on the same side of 1 (the same controller has the smaller error)."]
    if extra:
        for title, table in extra.get("markdown_sections", {}).items():
            lines += ["", f"## {title}", "", table]
    lines += ["", "Per-case descriptions:", ""]
    lines += [f"- **{r['case']}** ({r['source']}): {r['description']}" for r in rows]
    return "\n".join(lines) + "\n"
