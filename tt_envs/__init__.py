"""tt-envs: Gymnasium/MuJoCo environments for compliant motion (hybrid control vs target tracking).

Importing the package registers the environment ids (Gymnasium has no plugin auto-loading)::

    import gymnasium as gym
    import tt_envs

    gym.register_envs(tt_envs)  # keeps linters from flagging the import as unused
    env = gym.make("TargetTrack-Planar-v0", controller="hybrid")

``gym.make_vec(id, num_envs=N)`` builds the batched vector env (``tt_envs.vector``: N envs stepped in
one compiled, threaded call); ``vectorization_mode="sync"`` / ``"async"`` gives Gymnasium's own.

``gym.make("tt_envs:TargetTrack-Planar-v0")`` works in a process that never imported tt_envs.
"""

from gymnasium.envs.registration import register
from gymnasium.envs.registration import registry as gym_registry

from tt_envs.registry import ENV_IDS, ROBOTS

__version__ = "0.5.0"

for _robot in ROBOTS:
    if _robot.env_id not in gym_registry:
        register(id=_robot.env_id, entry_point=_robot.entry_point, vector_entry_point=_robot.vector_entry_point,
                 disable_env_checker=False)

__all__ = ["ENV_IDS", "ROBOTS", "__version__"]
