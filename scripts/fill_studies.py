"""Fill the study tables of ``docs/guides/studies.md`` from the committed results (no simulation).

    python scripts/fill_studies.py          # make eval runs it after the studies' reports

The page's tables sit between ``<!-- MAP -->``, ``<!-- IDENTIFICATION -->``, ``<!-- LEARNERS -->``,
``<!-- AGENTS -->`` and ``<!-- ACTION-SPACES -->`` markers (each closed by ``<!-- /NAME -->``); this script
rewrites what is between them from ``results/headroom/cells/*.json`` (the identification table from their
``identification`` key, written by ``tt-headroom identify``), ``results/identification/summary.json``
(``tt-headroom identify-report``, the learners), ``results/headroom/agents/*.json`` and
``results/action-spaces/curves.md``, so the page and the results cannot disagree. ``--check`` exits 1
if the page is not what the results give (a test runs it).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "guides" / "studies.md"
LAW_SHORT = {"hybrid": "HC", "target_tracking": "TT"}


def _pct(v: float) -> str:
    return f"{100 * v:+.1f} %"


def map_table(results: Path) -> str:
    rows = ["| robot | family | best constant (law) | best constant, first N | oracle constant | oracle schedule | "
            "floor | headroom | of which identification | above floor | agent |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for path in sorted((results / "headroom" / "cells").glob("*.json")):
        c = json.loads(path.read_text())
        law = c["best_constant_law"]
        early = c["laws"][law]["heldout_penalised"]
        best = f"{c['best_constant']:.3f} ({LAW_SHORT[law]})" + (
            f", {early} of {c['n_heldout']} ended early" if early else "")
        agent = "-" if c.get("agent") is None else f"{c['agent']:.3f}"
        rows.append(f"| {c['robot']} | {c['family']} | {best} | {c['best_constant_first']:.3f} | "
                    f"{c['oracle_constant']:.3f} | {c['oracle_schedule']:.3f} | {c['floor_first']:.3f} | "
                    f"**{100 * c['headroom']:.1f} %** | {100 * c['oracle_constant_gap']:.1f} % | "
                    f"{100 * c['headroom_above_floor']:.0f} % | {agent} |")
    return "\n".join(rows)


def agents_table(results: Path) -> str:
    rows = ["| cell | headroom | best constant | agent, mean [95 % interval] | change of the mean | "
            "mean per-scenario change [95 %] | wins | seeds | half the headroom reached? |",
            "|---|---|---|---|---|---|---|---|---|"]
    for path in sorted((results / "headroom" / "agents").glob("*.json")):
        a = json.loads(path.read_text())
        bc = a["best_constant"]
        change = (a["agent_mean"] - bc) / bc
        seeds = ", ".join(f"{100 * (r['mean_cost'] - bc) / bc:+.1f}" for r in a["runs"])
        lo, hi = a["agent_ci95"]
        rlo, rhi = a["relative_change_ci95"]
        wins = f"{sum(a['wins_per_seed'])}/{a['n_scenarios'] * len(a['runs'])}"
        half = "yes" if change <= -0.5 * a["headroom"] else "no"
        centre = "" if a.get("centre_is_cell_constant", True) else " (centred on the map's earlier constant)"
        rows.append(f"| {a['cell']} ({LAW_SHORT[a['law']]}){centre} | {100 * a['headroom']:.1f} % | {bc:.3f} | "
                    f"{a['agent_mean']:.3f} [{lo:.3f}, {hi:.3f}] | {_pct(change)} (seeds: {seeds}) | "
                    f"{_pct(a['relative_change_mean'])} [{100 * rlo:+.1f}, {100 * rhi:+.1f}] | {wins} | "
                    f"{len(a['runs'])} | {half} |")
    return "\n".join(rows)


def identification_table(results: Path) -> str:
    """The identifiable oracle and the task-context constant of every cell ``tt-headroom identify`` ran."""
    rows = ["| robot | family | law | N | best constant, first N | oracle constant (own episode) | "
            "identifiable oracle | identifiable headroom | wins | task context, first N | "
            "best constant / task context, all 20 | task context ended early |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for path in sorted((results / "headroom" / "cells").glob("*.json")):
        c = json.loads(path.read_text())
        d = c.get("identification")
        if d is None:
            continue
        wins = sum(r["identifiable_oracle"] < r["best_constant"] for r in d["scenarios"])
        early = sum(d["task_context_map"]["heldout_ended_early"])
        rows.append(f"| {c['robot']} | {c['family']} | {LAW_SHORT[d['law']]} | {d['n_oracle']} | "
                    f"{d['best_constant']:.3f} | {d['oracle_constant']:.3f} | {d['identifiable_oracle']:.3f} | "
                    f"**{100 * d['identifiable_headroom']:+.1f} %** | {wins}/{d['n_oracle']} | "
                    f"{d['task_context']:.3f} | {d['best_constant_all']:.3f} / {d['task_context_all']:.3f} | "
                    f"{early} of {len(d['task_context_map']['heldout_costs'])} |")
    return "\n".join(rows)


def learners_table(results: Path) -> str:
    """The learners of every cell ``tt-headroom learn`` ran (``results/identification/summary.json``)."""
    rows = ["| cell | identifiable headroom | best constant -> target | learner | mean, first N | change [95 %] | "
            "share of headroom | half taken | budget-matched constant (headroom left over it) | learner vs it [95 %] | "
            "ended early (learner / constant, of 20) |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    path = results / "identification" / "summary.json"
    for r in json.loads(path.read_text()) if path.is_file() else []:
        for name, e in r.get("learners", {}).items():
            lo, hi = e["rel_change_ci95"]
            bm, bci = e.get("budget_matched_constant"), e.get("rel_change_vs_budget_matched_ci95")
            seeds = f"{len(e['seeds'])} seed{'s' if len(e['seeds']) != 1 else ''}"
            rows.append(
                f"| {r['robot']}-{r['family']} ({LAW_SHORT[r['law']]}) | {_pct(r['identifiable_headroom'])} | "
                f"{r['best_constant']:.3f} -> {e['target']:.3f} | {name} ({seeds}) | "
                f"{e['mean']:.3f} | {_pct(e['rel_change'])} [{100 * lo:+.1f}, {100 * hi:+.1f}] | "
                f"{100 * e['share_of_headroom']:.0f} % | {'yes' if e['takes_half'] else 'no'} | "
                + ("-" if bm is None else f"{bm:.3f} ({_pct((bm - r['identifiable_oracle']) / bm)})") + " | "
                + ("-" if bci is None else f"{100 * bci[0]:+.1f} to {100 * bci[1]:+.1f} %")
                + f" | {e['ended_early_all_max']} / {e['best_constant_ended_early_all']} |")
    return "\n".join(rows)


def action_spaces_tables(results: Path) -> str:
    """The per-robot sections of curves.md (``## robot`` becomes a bold line inside the page)."""
    text = (results / "action-spaces" / "curves.md").read_text()
    body = text[text.index("\n## ") + 1:]
    return re.sub(r"^## (.+)$", r"**\1**", body, flags=re.MULTILINE).strip()


def filled(page: str, results: Path) -> str:
    for name, make in (("MAP", map_table), ("IDENTIFICATION", identification_table), ("LEARNERS", learners_table),
                       ("AGENTS", agents_table), ("ACTION-SPACES", action_spaces_tables)):
        start, end = f"<!-- {name} -->", f"<!-- /{name} -->"
        if start not in page or end not in page:
            raise SystemExit(f"{PAGE}: the markers {start} ... {end} are missing")
        a, b = page.index(start) + len(start), page.index(end)
        page = page[:a] + "\n" + make(results) + "\n" + page[b:]
    return page


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", type=Path, default=ROOT / "results")
    p.add_argument("--check", action="store_true", help="exit 1 if the page differs from what the results give")
    args = p.parse_args(argv)
    page = PAGE.read_text()
    new = filled(page, args.results)
    if args.check:
        if new != page:
            print(f"{PAGE} is out of date: python scripts/fill_studies.py", file=sys.stderr)
            return 1
        return 0
    if new != page:
        from baselines.io import atomic_write_text

        atomic_write_text(PAGE, new)
    print(f"{PAGE.relative_to(ROOT)}: study tables from {args.results}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
