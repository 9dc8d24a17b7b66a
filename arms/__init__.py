"""Serial arms: kinematics in JAX, joint- and task-space trajectories, C-space fields."""

from potnav.arms.chain import (
    MODELS,
    TASKS,
    Arm,
    Link,
    end_pose,
    forward_kinematics,
    jacobian,
    joint_origins,
    lab_arm,
    model,
    planar_2r,
    puma560,
)

__all__ = [
    "Arm",
    "Link",
    "TASKS",
    "MODELS",
    "model",
    "planar_2r",
    "lab_arm",
    "puma560",
    "forward_kinematics",
    "end_pose",
    "joint_origins",
    "jacobian",
]
from potnav.arms.ik import SINGULAR_RTOL, IKResult, IKStatus, inverse_kinematics, target_pose  # noqa: E402

__all__ += ["IKStatus", "IKResult", "inverse_kinematics", "target_pose", "SINGULAR_RTOL"]
from potnav.arms.joint import JOINT_PROFILES, joint_trajectory, profile_time  # noqa: E402

__all__ += ["JOINT_PROFILES", "joint_trajectory", "profile_time"]
from potnav.arms.task import PROBLEMS, TaskProblem, TaskTrajectory, task_line, task_trajectory  # noqa: E402

__all__ += ["PROBLEMS", "TaskProblem", "TaskTrajectory", "task_trajectory", "task_line"]
from potnav.arms.cspace import ARM_WORLDS, ArmField, ArmSpec, arm_field, arm_world, cspace_grid  # noqa: E402

__all__ += ["ArmField", "ArmSpec", "arm_field", "arm_world", "cspace_grid", "ARM_WORLDS"]
