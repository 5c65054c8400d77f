"""Gymnasium environments on the swarmsteer core.

Importing this module registers ``swarmsteer/Gather-v0`` (:class:`GatherEnv`)::

    import gymnasium as gym
    import swarmsteer.envs

    env = gym.make("swarmsteer/Gather-v0", map="channel.png", target=(35, 255))
    envs = gym.make_vec("swarmsteer/Gather-v0", num_envs=16,
                        vectorization_mode="vector_entry_point",
                        map="channel.png", target=(35, 255))

The vector form (:class:`GatherVectorEnv`) steps every episode in one native call.
"""

import gymnasium

from .gather import GatherEnv
from .vector import GatherVectorEnv

__all__ = ["GatherEnv", "GatherVectorEnv"]

ENV_ID = "swarmsteer/Gather-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(
        id=ENV_ID,
        entry_point="swarmsteer.envs.gather:GatherEnv",
        vector_entry_point="swarmsteer.envs.vector:GatherVectorEnv",
    )
