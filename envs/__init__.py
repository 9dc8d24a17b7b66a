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

``gymnasium.make_vec`` steps thousands of them with the JAX twin, NumPy in and out
(:class:`envs.TwinVectorEnv`):

>>> vec = gymnasium.make_vec("potnav/PointNav-v0", num_envs=8, world="u_trap")
>>> obs, info = vec.reset(seed=0)
>>> obs.shape, info["is_success"].shape
((8, 6), (8,))
"""

import gymnasium as _gym

from potnav.envs.arm import ArmExecution, ArmParams, PymunkArm, execute_arm
from potnav.envs.env import MAX_EPISODE_STEPS, MAX_RAYS, PotentialNavEnv
from potnav.envs.policies import GradientPolicy, evaluate_policy
from potnav.envs.simulation import Contact, PointRobot, RobotParams, convex_pieces
from potnav.envs.tracking import TRACKING_ROBOT, Execution, execute
from potnav.envs.twin import AutoReset, PointNavTwin, TwinParams, TwinState, make_twin, twin_params
from potnav.envs.twin_vector import TwinVectorEnv, make_twin_vector_env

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
    "TwinVectorEnv",
    "make_twin_vector_env",
    "ArmParams",
    "PymunkArm",
    "ArmExecution",
    "execute_arm",
]

ENV_ID = "potnav/PointNav-v0"

if ENV_ID not in _gym.registry:
    # The env truncates itself only when built directly; under gymnasium.make the TimeLimit
    # wrapper does (so make's own max_episode_steps keyword governs). make_vec with
    # vectorization_mode="vector_entry_point" (its default here) steps the JAX twin.
    _gym.register(
        ENV_ID,
        entry_point="potnav.envs.env:PotentialNavEnv",
        vector_entry_point="potnav.envs.twin_vector:make_twin_vector_env",
        max_episode_steps=1000,
        kwargs={"max_episode_steps": None},
    )
