"""The compiled engine: one agent step, written once as a template and built per (robot, law).

- ``template.py``: the step's source (physics loop, agent step, batched step), with placeholder hooks;
  never run itself.
- ``parts.py``: what the template inlines (observation, action, reward terms, the stop's charge).
- ``build.py``: ``make_step`` writes the template with one robot's three hooks and one law's kernel as a
  module in the cache folder and imports it (compiled), or runs the same text as plain Python (the
  reference loop). The one way from template to step: template -> ``make_step`` -> ``CompiledStep``.
- ``records.py``: the named records the step reads and writes, and the batch allocator.
- ``episode.py``: the terminated/truncated rule; ``mjc.py``: MuJoCo's C functions by address;
  ``sync.py``: the batched step's worker threads.

The env (``tt_envs.envs``) owns the buffers and builds the records (``envs/buffers.py``); the engine
knows no robot.
"""
