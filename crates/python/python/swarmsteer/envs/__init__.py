"""Gymnasium environments on the swarmsteer core.

Importing this module registers ``swarmsteer/Gather-v0`` (:class:`GatherEnv`)::

    import gymnasium as gym
    import swarmsteer.envs

    env = gym.make("swarmsteer/Gather-v0", map="channel.png", target=(35, 255))
"""

import gymnasium

from .gather import GatherEnv

__all__ = ["GatherEnv"]

ENV_ID = "swarmsteer/Gather-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="swarmsteer.envs.gather:GatherEnv")
