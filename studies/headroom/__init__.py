"""``tt-headroom``: the headroom map. Where does a within-episode gain schedule beat the best constant gains?

    tt-headroom run --robots planar puma --families stationary --budget 8192 --out results/headroom
    tt-headroom run --robots planar --budget 16 --per-trial 2 --first 2 --oracle-trials 4 --schedule-trials 4
    tt-headroom agent --robot puma --family stationary --results results/heldout-puma/results.json
    tt-headroom report --out results/headroom          # table + figure from the JSON only (make eval)
    tt-headroom identify --out results/headroom --ident-first 10 --replicas 3   # issue 22: identify.py
    tt-headroom learn --cells results/headroom --out results/identification --workers 2  # learners.py
    tt-headroom identify-report --cells results/headroom --out results/identification

One *cell* is (robot, scenario family). Costs are held-out mean episode costs (``episode_metrics["cost"]``
= -return) on the cell's held-out set (``tt_envs.scenarios.load_heldout("ROBOT")`` for ``stationary``,
``"ROBOT-FAMILY"`` otherwise), each episode run as ``tt-eval --suite heldout-ROBOT`` runs it: the
scenario pinned, reset seed ``--eval-seed + index``. A cell computes:

1. **best_constant**: ONE constant gain vector per law (HC ``hybrid`` and TT ``target_tracking``) found
   on *training* scenarios only (the family's ``randomize`` draws, seeds from tt-tune's stream minus
   every seed the held-out set was drawn with or is evaluated with), then run on the held-out set.
   The search is over log10 multipliers ``m`` in ``[-D, D]`` (``--gain-decades D``, default 2) around
   the env's nominal (paper) gains, each trial the mean cost of the same ``M`` training scenarios
   (``--per-trial``; common random numbers). ``--budget`` episodes per law (the budget of the agent
   it is compared with): ``--coarse-fraction`` of them on a Latin hypercube over the box plus the
   nominal point, the rest on CMA-ES (the ``cmaes`` package) restarted ``--restarts`` times from the
   best distinct coarse points whose episodes all ended without a penalty (stable starts, so the
   cliff of force-limit episodes, each costing more than any finished one, cannot stall it;
   distinct = at least
   ``--min-distance`` decades apart in some gain). A restart that converges early hands its budget
   on; after the planned restarts, any budget left restarts from the best point. If a gain of the
   best point lies within 0.1 decade of the box's edge, the law's search is run again with
   ``D + --widen-step`` (up to ``--max-widen`` times); an edge that remains is flagged. The cell's
   best_constant is the law with the lower mean cost on 16 *validation* scenarios of the training
   distribution (seeds disjoint from training and held-out; the held-out set picks nothing: a search's
   own objective is optimistic, and on the platform HC's best on 6 training scenarios tripped the force
   limit on 3 of 20 held-out ones while TT's did not);
   both laws' held-out costs are reported. Convergence: best-so-far objective against episodes, per
   stage and restart, and the spread of the restarts' final values.
2. **oracle_constant**: for each of the first ``--first`` held-out scenarios, CMA-ES over the same
   gains of the best law ON that scenario's held-out episode (``--oracle-trials`` episodes),
   warm-started at (and including) the best constant: an upper bound for any policy that holds its
   gains, never a method.
3. **oracle_schedule**: privileged within-episode schedule, ``log10(K/K0) = c + s * feature(state)``
   per gain, read every agent step (``agent_dt`` 0.02 s, ``action_mode="gains"``; the action is
   ``clip((c + s f) / D, -1, 1)``) from ``env.unwrapped.privileged_state()`` through the family's
   feature (:data:`FEATURES`); ``c, s`` tuned per scenario by CMA-ES (``--schedule-trials``
   episodes) warm-started at the scenario's oracle constant with ``s = 0``. Per scenario the value
   is ``min(schedule, oracle_constant)``, so it never exceeds the constant oracle. ``s`` is searched
   as ``s * scale`` in ``[-D, D]`` (``scale``: the feature's typical size). For a binary feature
   ``c + s f`` *is* the two-level schedule (``c_off = c``, ``c_on = c + s``).
4. **floor** (per scenario, then the mean): what the available information cannot remove:

   * the t = 0 row, exactly: the reward integrates the log from row 0, the state at t = 0 before
     any torque acts, so ``dt (w_x ||S X_e(0)|| / x_scale + w_f ||(I-S) F_e(0)|| / f_scale)`` is
     paid by every controller (read from one physics step of the env; the initial force is the
     surface's penetration force, the initial position error the trajectory's start gap);
   * the sensor bias, every later row: the law sees only ``F + b`` and the bias is not identifiable
     from the reading (an unknown surface offset shifts it the same way), so a controller that
     holds its reading at the desired force leaves ``|b|`` (times sqrt of the force axes) of true
     force error: ``w_f |b| sqrt(n_f) (N - 1) dt / f_scale``. This is the floor of regulating the
     reading perfectly, not a bound on every controller: one with a steady-state offset of just
     ``-b`` would pass it by luck; no gains can *know* to do that.

   Not included (not provable here without a dynamics bound): the force's rise from the initial
   contact and the initial position gap's closing under the torque limits (a bound needs the
   arm's largest tool acceleration; for the arms it is milliseconds, ~1e-3 of cost; the Stewart
   platform starts a trajectory amplitude off its path, so its true floor is higher), sensor noise
   passed by a finite-bandwidth loop, and a desired-force step's transient.
5. **headroom** = ``(bc - os) / bc`` and ``headroom_above_floor`` = ``(bc - os) / (bc - floor)``, with
   ``bc``, ``os`` and ``floor`` the means over the SAME first ``--first`` scenarios (``best_constant``
   itself is the mean over the whole held-out set; ``best_constant_first`` is the one used here).

Output (``--out``, default ``results/headroom``): ``cells/ROBOT-FAMILY.json`` per cell (written
atomically as soon as the cell is done; a done cell is skipped unless ``--overwrite``), the map
``headroom.json`` (one row per cell: ``robot, family, best_constant, oracle_constant, oracle_schedule,
floor, headroom, agent`` and more), ``headroom.md`` and ``headroom.png``. ``agent`` is null until
``tt-headroom agent`` reads a ``tt-eval --suite heldout-...`` result (its ``--method``, default
``trained``) into the cell.
"""
