"""Serial arms: kinematics in JAX, joint- and task-space trajectories, C-space fields.
Names load from their modules on first use."""

from potnav.worlds.lazy import lazy_names

__getattr__, __dir__, __all__ = lazy_names(
    __name__,
    {
        "chain": (
            "Arm",
            "Link",
            "MODELS",
            "model",
            "planar_2r",
            "lab_arm",
            "puma560",
            "forward_kinematics",
            "end_pose",
            "joint_origins",
            "jacobian",
        ),
        "ik": ("IKStatus", "IKResult", "inverse_kinematics", "target_pose", "SINGULAR_RTOL"),
        "joint": ("joint_trajectory", "profile_time"),
        "task": ("PROBLEMS", "TaskProblem", "TaskTrajectory", "task_trajectory", "task_line"),
        "cspace": ("ArmField", "ArmSpec", "arm_field", "arm_world", "cspace_grid"),
        "names": ("TASKS", "MODEL_NAMES", "JOINT_PROFILES", "ARM_WORLDS"),
    },
    globals(),
)
