"""Studies over the environments, the baselines and the agents: the headroom map (studies.headroom,
tt-headroom), the per-scenario oracle (studies.oracle, tt-oracle), seed sweeps (studies.sweep, tt-sweep),
learning curves and the hyperparameter search on validation scenarios (studies.curves, tt-curves) and
the scheduling agents' evaluation against their cell's best constant (studies.schedule). The top of
the layering: it may import agents, baselines and tt_envs; nothing imports it."""
