"""Evaluate trained gain-scheduling agents against the best constant of their headroom cell, and fill
the map's ``agent`` column: :mod:`studies.schedule` with this repository's ``results/headroom`` as the
default ``--map`` (``make eval`` runs it for every ``models/*_schedule``).

    python scripts/schedule_agents.py --cell puma-stiffness_patches --runs models/puma_stiffness_patches_schedule/seed*
"""

from __future__ import annotations

from pathlib import Path

from studies.schedule import main

ROOT = Path(__file__).resolve().parents[1]

if __name__ == "__main__":
    main(default_map=ROOT / "results" / "headroom", source="scripts/schedule_agents.py")
