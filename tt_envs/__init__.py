"""tt-envs: Gymnasium/MuJoCo environments for compliant motion (hybrid control vs target tracking).

Importing the package registers the environment ids (Gymnasium has no plugin auto-loading)::

    import gymnasium as gym
    import tt_envs

    gym.register_envs(tt_envs)  # keeps linters from flagging the import as unused
    env = gym.make("TargetTrack-Planar-v0", controller="hybrid")

``gym.make("tt_envs:TargetTrack-Planar-v0")`` works in a process that never imported tt_envs.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

ENV_IDS = {
    "TargetTrack-Planar-v0": "tt_envs.envs.planar:PlanarWallEnv",
    "TargetTrack-Stewart-v0": "tt_envs.envs.stewart:StewartPlaneEnv",
    "TargetTrack-PUMA-v0": "tt_envs.envs.puma:PumaWallEnv",
}

for _env_id, _entry in ENV_IDS.items():
    if _env_id not in registry:
        register(id=_env_id, entry_point=_entry, disable_env_checker=False)

__all__ = ["ENV_IDS", "__version__"]
