"""The Pymunk point robot (and the 2R arm), trajectory tracking, the Gymnasium environment and baselines.

Importing ``envs`` registers ``potnav/PointNav-v0`` (Gymnasium also resolves
``gymnasium.make("potnav.envs:potnav/PointNav-v0")`` with no import):

>>> import gymnasium
>>> from potnav import envs
>>> gymnasium.register_envs(envs)
>>> env = gymnasium.make("potnav/PointNav-v0", world="u_trap")
>>> obs, info = env.reset(seed=0)
>>> obs.shape, info["is_success"]
((6,), False)
"""

import gymnasium as _gym

from potnav.envs.arm import ArmExecution, ArmParams, PymunkArm, execute_arm
from potnav.envs.env import MAX_EPISODE_STEPS, MAX_RAYS, PotentialNavEnv
from potnav.envs.policies import GradientPolicy, evaluate_policy
from potnav.envs.simulation import Contact, PointRobot, RobotParams, convex_pieces
from potnav.envs.tracking import TRACKING_ROBOT, Execution, execute
from potnav.envs.twin import AutoReset, PointNavTwin, TwinParams, TwinState, make_twin, twin_params

__all__ = [
    "RobotParams",
    "PointRobot",
    "Contact",
    "convex_pieces",
    "execute",
    "Execution",
    "TRACKING_ROBOT",
    "PotentialNavEnv",
    "MAX_EPISODE_STEPS",
    "MAX_RAYS",
    "GradientPolicy",
    "evaluate_policy",
    "ENV_ID",
    "PointNavTwin",
    "TwinParams",
    "TwinState",
    "AutoReset",
    "make_twin",
    "twin_params",
    "ArmParams",
    "PymunkArm",
    "ArmExecution",
    "execute_arm",
]

ENV_ID = "potnav/PointNav-v0"

if ENV_ID not in _gym.registry:
    # The env truncates itself only when built directly; under gymnasium.make the TimeLimit
    # wrapper does (so make's own max_episode_steps keyword governs).
    _gym.register(
        ENV_ID,
        entry_point="potnav.envs.env:PotentialNavEnv",
        max_episode_steps=1000,
        kwargs={"max_episode_steps": None},
    )
