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
             "the integrals are rate-independent. The benchmark columns, with each env's success criteria (the env "
             "pages' *Success*; by default): peak normal force, time above 1.5 x the desired force, the fractions "
             "of the contact time with the force within 20 % of the desired and of the time with the pose error "
             "within the robot's tolerance, and success (no protective stop, contact and both fractions >= 0.9; "
             "`nan`: a case with no force axis).", ""]
    head = ["case", "controller", "source"]
    for k in keys:
        head += [f"{k} ours", f"{k} paper"]
    head += ["∫‖F_e‖dt (N s)", "∫‖X_e‖dt (m s)", "mean F [2,12] s (N)", "contact held t>1 s", "diverged",
             "force limit", "peak F (N)", "over-force (s)", "F in band", "X in tol.", "success"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["case"], r["controller"], r["source"]]
        for k in keys:
            cells += [r.get(k), r["paper"].get(k)]
        cells += [r["force_integral"], r["position_integral"], r["mean_force_2_12"], r["contact_held_after_1s"],
                  r["diverged"], bool(r["force_limit_exceeded"]), r["max_normal_force"], r["overforce_time"],
                  r["force_in_band"], r["position_in_tolerance"], bool(r["success"])]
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


# --------------------------------------------------------------------------- held-out comparison
#: Summary columns of the held-out report: (header, summary key).
HELDOUT_COLUMNS = (
    ("mean cost", "mean_cost"), ("std", "std_cost"), ("median", "median_cost"), ("worst", "worst_cost"),
    ("best", "best_cost"), ("mean combined error", "mean_combined_error"),
    ("safety terminations", "safety_terminations"), ("divergences", "divergences"),
    ("success rate", "success_rate"), ("mean over-force (s)", "mean_overforce_time"),
    ("peak F (N)", "peak_normal_force"), ("mean F in band", "mean_force_in_band"),
    ("mean X in tol.", "mean_position_in_tolerance"),
    ("mean cost / paper_tt", "mean_cost_vs_paper_tt"), ("combined error / paper_tt", "mean_combined_error_vs_paper_tt"),
    ("scenarios better than paper_tt", "wins_vs_paper_tt"),
)


def heldout_summary_table(results: dict[str, Any]) -> str:
    """Method x [mean, std, median, worst, best cost, combined error, safety, ratios]: the headline."""
    head = ["method"] + [h for h, _ in HELDOUT_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, s in results["summary"].items():
        cells = [name] + [s.get(k) for _, k in HELDOUT_COLUMNS]
        cells[-1] = f"{s['wins_vs_paper_tt']}/{s['paired_with_paper_tt']}"
        lines.append("| " + " | ".join(_fmt(v) for v in cells) + " |")
    return "\n".join(lines) + "\n"


def heldout_markdown(results: dict[str, Any]) -> str:
    rows = results["rows"]
    methods = list(results["summary"])
    n = results["n_scenarios"]
    lines = [f"# Held-out comparison `{results['suite']}`", "",
             f"{results['env_id']}, {n} scenario(s) from `{results['heldout_file']}`, every episode made with the "
             f"held-out env keywords `{results['heldout_env_kwargs']}`"
             + (f" and the overrides `{results['overrides']}`" if results.get("overrides") else "")
             + f", `randomize=False`, reset with seed {results['seed']} + the scenario's index and the scenario "
             "pinned.", "",
             "**cost** = minus the episode return = combined error + penalties (lower is better); **combined error** "
             "= the weighted, normalised error integral `w_x ∫‖S X_e‖dt / x_scale + w_f ∫‖(I-S) F_e‖dt / f_scale`; "
             "**safety terminations**: episodes ended by the contact-force limit (a protective stop at the physics "
             "step); **success rate**, **over-force** (s above 1.5 x the desired force), **peak F** (the largest "
             "normal force of any episode), **F in band** (fraction of the contact time within 20 % of the desired "
             "force) and **X in tol.** (fraction of the time within the robot's pose tolerance): the env pages' "
             "*Success*, with their default criteria unless the env keywords above set `success`; std is over "
             "scenarios (ddof 0); ratios are of means, against `paper_tt`.", "",
             "## Summary", "", heldout_summary_table(results)]
    lines += ["## Methods", ""]
    for name, m in results["methods"].items():
        lines.append(f"- **{name}**: {m['description']}" + (f" (`{m['source']}`)" if m.get("source") else ""))
        lines += [f"  - note: {note}" for note in m.get("notes", [])]
    by = {(r["scenario"], r["method"]): r for r in rows}
    scen = [s["name"] for s in results["scenarios"]]
    lines += ["", "## Cost per scenario", "",
              "Cost (combined error in brackets); `S` marks a safety termination, `D` a divergence, `F` an "
              "episode that did not succeed.", ""]
    head = ["scenario", *methods, "best"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for s in scen:
        cells, done = [s], [m for m in methods if (s, m) in by]
        for m in methods:
            r = by.get((s, m))
            if r is None:
                cells.append("-")
                continue
            flags = ("S" if r["force_limit_exceeded"] else "") + ("D" if r["diverged"] else "") + \
                ("" if r.get("success") else "F")
            cells.append(f"{_fmt(r['cost'])} ({_fmt(r['combined_error'])}){' ' + flags if flags else ''}")
        cells.append(min(done, key=lambda m: by[(s, m)]["cost"]) if done else "-")
        lines.append("| " + " | ".join(cells) + " |")
    resolved = {r["scenario"]: r.get("scenario_resolved") or {} for r in rows}
    params: list[str] = []
    for s in results["scenarios"]:
        params += [k for k in (*s, *resolved.get(s["name"], {})) if k != "name" and k not in params]
    if params:
        lines += ["", "## Scenario parameters", "",
                  "The values the episodes ran with (`info['scenario']`); the held-out file pins those it names, "
                  "the others are the env's defaults (`-`: not reported).", "",
                  "| scenario | " + " | ".join(params) + " |", "|" + "---|" * (len(params) + 1)]
        for s in results["scenarios"]:
            used = {**s, **resolved.get(s["name"], {})}
            lines.append("| " + " | ".join([s["name"]] + [_fmt(used.get(k)) for k in params]) + " |")
    if results.get("figures"):
        lines += ["", "## Figures", "", "![cost per scenario](cost_per_scenario.png)", "",
                  f"Scenario `{results.get('representative_scenario')}` (the median cost of `paper_tt`), "
                  "desired dashed, actual solid:", "", "![representative scenario](representative_scenario.png)"]
    lines += ["", f"Wall time {results.get('wall_time_s', 0.0):.1f} s (the first episode includes the compiled "
              "inner loop's one-off build)."]
    return "\n".join(lines) + "\n"


def write_heldout_reports(out_dir, results: dict[str, Any]) -> None:
    atomic_write_json(f"{out_dir}/results.json", results)
    atomic_write_text(f"{out_dir}/results.md", heldout_markdown(results))
