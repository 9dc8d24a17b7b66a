"""The names the arms' functions take (plain Python: the CLI builds its options from them
without loading JAX)."""

__all__ = ["TASKS", "MODEL_NAMES", "JOINT_PROFILES", "ARM_WORLDS"]

#: The task spaces: what inverse kinematics matches and what the Jacobian's rows are.
TASKS = ("xy", "xyz", "pose")
#: The arm models of :func:`arms.model` (:data:`arms.MODELS`).
MODEL_NAMES = ("2r", "lab", "puma560")
#: The joint-space profiles of :func:`arms.joint_trajectory`.
JOINT_PROFILES = ("linear", "cubic", "quintic", "trapezoidal", "scurve")
#: Arm worlds by name: a polygon world and the arm, start and settings that go with it.
ARM_WORLDS = ("arm_post",)
