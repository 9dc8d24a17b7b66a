r"""Serial arms: Denavit-Hartenberg chains, forward kinematics and Jacobians in JAX.

A chain is a tuple of revolute :class:`Link` in the standard (distal) DH convention of the
lecture notes and of Corke's Robotics Toolbox: link ``i`` is
:math:`A_i = R_z(\theta_i)\,T_z(d_i)\,T_x(a_i)\,R_x(\alpha_i)` with
:math:`\theta_i = \mathrm{offset}_i \pm q_i` (``flip`` takes the minus sign, as the
Toolbox's ``flip=True`` does), between a ``base`` and a ``tool`` transform. Frame 0 is the
base, frame ``i`` the output of link ``i``, and the last frame the end effector (the tool).

Each :class:`Arm` names its ``task``: ``"xy"`` (a planar arm: the end effector's x, y),
``"xyz"`` (position only) or ``"pose"`` (position and orientation, a 4x4 transform; rotations
convert to and from angle-axis with SciPy's ``Rotation``).

Shipped models: :func:`planar_2r` (the notes' 2-DOF arm of Niku sec. 5.4), :func:`lab_arm`
(the notes' 3-DOF lab arm: two 9-inch links on an 8-inch base, pointing up at zero) and
:func:`puma560` (the Puma 560 of Corke's toolbox, from Corke and Armstrong-Helouvry 1995).

Every function of ``q`` here is JAX (traceable, float64 under ``jax_enable_x64``); the
public ones take ``q`` with any leading axes.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from potnav.arms.names import MODEL_NAMES, TASKS
from potnav.worlds.checks import ParameterError, fail, finite, positive

__all__ = [
    "Link",
    "Arm",
    "planar_2r",
    "lab_arm",
    "puma560",
    "MODELS",
    "model",
    "forward_kinematics",
    "end_pose",
    "joint_origins",
    "jacobian",
    "check_q",
]


@dataclasses.dataclass(frozen=True)
class Link:
    """One revolute joint and the link after it, standard DH: ``a`` (length, along the new
    x), ``alpha`` (twist, rad), ``d`` (offset along the old z), ``offset`` (added to the
    joint angle, rad), ``flip`` (the joint turns the other way) and ``qlim`` (the joint's
    limits, rad, ``lo < hi``)."""

    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    offset: float = 0.0
    flip: bool = False
    qlim: tuple = (-math.pi, math.pi)


@dataclasses.dataclass(frozen=True, eq=False)
class Arm:
    """A serial arm of revolute joints (see the module docstring). Hashed by identity: the
    compiled kinematics of an arm are built once per object.

    Attributes:
      name, description: words.
      links: a tuple of :class:`Link`.
      task: one of :data:`TASKS`.
      base, tool: 4x4 homogeneous transforms (the identity by default).
      units: of the lengths (``"m"``; the notes' lab arm is in inches).
      named: named configurations (``{"home": (...)}``), rad.
    """

    name: str
    links: tuple
    task: str = "xyz"
    base: tuple = tuple(map(tuple, np.eye(4)))
    tool: tuple = tuple(map(tuple, np.eye(4)))
    units: str = "m"
    description: str = ""
    named: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.task not in TASKS:
            fail(f"Arm {self.name!r}", "task", f"one of {', '.join(TASKS)}", self.task)
        if not self.links:
            raise ParameterError(f"Arm {self.name!r}: no links")
        for i, ln in enumerate(self.links):
            owner = f"Arm {self.name!r} link {i}"
            for attr in ("a", "alpha", "d", "offset"):
                finite(owner, attr, getattr(ln, attr))
            if not isinstance(ln.flip, (bool, np.bool_)):
                fail(owner, "flip", "True or False", ln.flip)
            if np.shape(ln.qlim) != (2,):
                fail(owner, "qlim", "(lo, hi) with lo < hi", ln.qlim)
            lo, hi = (finite(owner, "qlim", v) for v in ln.qlim)
            if not lo < hi:
                fail(owner, "qlim", "(lo, hi) with lo < hi", ln.qlim)
        for name in ("base", "tool"):
            m = np.asarray(getattr(self, name), float)
            if (
                m.shape != (4, 4)
                or not np.all(np.isfinite(m))
                or not np.allclose(m[3], [0, 0, 0, 1])
                or not np.allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=1e-9)
            ):
                fail(
                    f"Arm {self.name!r}", name, "a finite 4x4 rigid transform", got=f"{m.tolist()}"
                )
        if self.task == "xy":
            if any(ln.alpha != 0 or ln.d != 0 for ln in self.links):
                raise ParameterError(
                    f"Arm {self.name!r}: an xy arm is planar (alpha = d = 0 on every link)"
                )
            for name in ("base", "tool"):
                m = np.asarray(getattr(self, name), float)
                if not (
                    np.allclose(m[:3, 2], [0, 0, 1], atol=1e-12)
                    and abs(m[2, 3]) <= 1e-12 * max(1.0, np.abs(m).max())
                    if name == "tool"
                    else np.allclose(m[:3, 2], [0, 0, 1], atol=1e-12)
                ):
                    raise ParameterError(
                        f"Arm {self.name!r}: an xy arm's {name} may only turn about z "
                        f"and move in the plane"
                    )
        for key, q in self.named.items():
            q = np.asarray(q, float)
            lim = np.array([ln.qlim for ln in self.links], float)
            if (
                q.shape != (len(self.links),)
                or not np.all(np.isfinite(q))
                or np.any(q < lim[:, 0])
                or np.any(q > lim[:, 1])
            ):
                fail(
                    f"Arm {self.name!r}",
                    f"named[{key!r}]",
                    f"{len(self.links)} joint angles within the limits",
                    q.tolist(),
                )

    @property
    def n(self) -> int:
        """The number of joints."""
        return len(self.links)

    @property
    def qlim(self) -> np.ndarray:
        """``[n, 2]`` joint limits, rad."""
        return np.array([ln.qlim for ln in self.links], float)

    @property
    def task_size(self) -> int:
        """The rows of the task Jacobian: 2, 3 or 6."""
        return {"xy": 2, "xyz": 3, "pose": 6}[self.task]

    @property
    def reach(self) -> tuple:
        """``(centre [3], r_min, r_max)``: every end-effector position lies in the shell
        ``r_min <= |p - centre| <= r_max`` (a proof, not an estimate). The centre is the
        first joint's fixed point at its ``d``; ``r_max`` sums the lengths of every link
        after it and of the tool (the exact outer radius of the planar arms and of the lab
        arm). ``r_min`` is the planar arms' hole ``|l1 - l2|`` and 0 otherwise; neither
        counts the joint limits, which can only shrink the reachable set."""
        base, tool = np.asarray(self.base), np.asarray(self.tool)
        ln = self.links
        centre = base[:3, 3] + base[:3, 2] * ln[0].d
        if self.task == "xy":
            lengths = [abs(x.a) for x in ln] + [float(np.hypot(*tool[:2, 3]))]
            r_max = sum(lengths)
            return centre, max(0.0, 2 * max(lengths) - r_max), r_max
        r_max = (
            abs(ln[0].a)
            + sum(math.hypot(x.a, x.d) for x in ln[1:])
            + float(np.linalg.norm(tool[:3, 3]))
        )
        return centre, 0.0, r_max

    @property
    def scale(self) -> float:
        """A length of the arm (its reach), for relative tolerances."""
        return max(self.reach[2], 1e-12)

    # -- JAX kinematics of one configuration ``q`` [n] --------------------------------------
    def frames(self, q):
        """``[n + 2, 4, 4]``: the base, every link's frame, the end effector (with the tool)."""
        q = jnp.asarray(q)
        dt = q.dtype if jnp.issubdtype(q.dtype, jnp.floating) else jnp.result_type(float)
        T = jnp.asarray(self.base, dt)
        out = [T]
        for i, ln in enumerate(self.links):
            th = ln.offset + (-q[i] if ln.flip else q[i])
            out.append(T := T @ _dh(th, ln.d, ln.a, ln.alpha, dt))
        out.append(T @ jnp.asarray(self.tool, dt))
        return jnp.stack(out)

    def pose(self, q):
        """The end effector's 4x4 transform."""
        return self.frames(q)[-1]

    def point(self, q):
        """The end effector's task position: ``[2]`` for an xy arm, else ``[3]``."""
        p = self.pose(q)[:3, 3]
        return p[:2] if self.task == "xy" else p

    def geometric_jacobian(self, q):
        """``[6, n]``: the end effector's linear velocity (rows 0-2) and angular velocity (rows
        3-5) per unit joint rate, both from ``jax.jacfwd`` (the angular part is the vee of
        dR/dq Rᵀ)."""
        q = jnp.asarray(q)
        dT = jax.jacfwd(self.pose)(q)  # [4, 4, n]
        R = self.pose(q)[:3, :3]
        W = jnp.einsum("ijn,kj->nik", dT[:3, :3], R)  # dR/dq_n R^T: skew
        w = jnp.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]])
        return jnp.concatenate([dT[:3, 3], w])

    def task_jacobian(self, q):
        """``[task_size, n]``: the rows of :meth:`geometric_jacobian` of the task."""
        J = self.geometric_jacobian(q)
        return J[:2] if self.task == "xy" else (J[:3] if self.task == "xyz" else J)

    def __repr__(self):
        return f"Arm({self.name!r}, {self.n} joints, task={self.task!r})"


def _dh(theta, d, a, alpha, dt):
    ct, st = jnp.cos(theta), jnp.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    z, o = jnp.zeros_like(ct), jnp.ones_like(ct)
    return jnp.stack(
        [
            jnp.stack([ct, -st * ca, st * sa, a * ct]),
            jnp.stack([st, ct * ca, -ct * sa, a * st]),
            jnp.stack([z, z + sa, z + ca, z + d]),
            jnp.stack([z, z, z, o]),
        ]
    ).astype(dt)


def check_q(arm: Arm, q, owner: str = "arms") -> np.ndarray:
    """``q`` as a float array ``[..., n]`` of finite joint angles, else a one-line error."""
    a = finite(owner, "q", q, array=True)
    if a.ndim == 0 or a.shape[-1] != arm.n:
        fail(
            owner,
            "q",
            f"joint angles of shape [..., {arm.n}] for {arm.name}",
            got=f"shape {a.shape}",
        )
    return a


@functools.lru_cache(maxsize=64)
def _vectorised(arm: Arm, what: str):
    fn = {
        "frames": arm.frames,
        "pose": arm.pose,
        "jacobian": arm.task_jacobian,
        "geometric": arm.geometric_jacobian,
        "point": arm.point,
    }[what]
    return jax.jit(
        lambda q: jnp.vectorize(
            fn,
            signature="(n)->"
            + {
                "frames": "(k,a,b)",
                "pose": "(a,b)",
                "jacobian": "(m,n)",
                "geometric": "(m,n)",
                "point": "(m)",
            }[what],
        )(q)
    )


def forward_kinematics(arm: Arm, q) -> np.ndarray:
    """``[..., n + 2, 4, 4]``: the base, every link frame and the end effector (see
    :meth:`Arm.frames`), for joint angles ``q`` ``[..., n]``.

    Examples:
      >>> import numpy as np
      >>> F = forward_kinematics(planar_2r(), np.radians([0.0, 90.0]))
      >>> F[-1, :2, 3].round(6).tolist()     # equal 1 m links: the elbow at (1, 0), the hand at (1, 1)
      [1.0, 1.0]
    """
    return np.asarray(
        _vectorised(arm, "frames")(jnp.asarray(check_q(arm, q, "forward_kinematics")))
    )


def end_pose(arm: Arm, q) -> np.ndarray:
    """``[..., 4, 4]``: the end effector's transform."""
    return np.asarray(_vectorised(arm, "pose")(jnp.asarray(check_q(arm, q, "end_pose"))))


def joint_origins(arm: Arm, q) -> np.ndarray:
    """``[..., n + 2, 3]``: the origins of the frames (the arm's skeleton, base to hand)."""
    return forward_kinematics(arm, q)[..., :3, 3]


def jacobian(arm: Arm, q, geometric: bool = False) -> np.ndarray:
    """``[..., task_size, n]`` the task Jacobian (``geometric``: ``[..., 6, n]``)."""
    return np.asarray(
        _vectorised(arm, "geometric" if geometric else "jacobian")(
            jnp.asarray(check_q(arm, q, "jacobian"))
        )
    )


# -- the models ---------------------------------------------------------------------------


def planar_2r(
    l1: float = 1.0,
    l2: float | None = None,
    *,
    qlim=((-math.pi, math.pi), (-math.pi, math.pi)),
    base=(0.0, 0.0),
) -> Arm:
    """The planar two-link arm of the notes (Niku sec. 5.4): joint 1 (α) at ``base``, joint 2
    (β) relative to link 1, links ``l1`` and ``l2`` (equal by default), metres.

    Examples:
      >>> arm = planar_2r(1.0)
      >>> arm.reach[1:]   # the annulus |l1 - l2| <= r <= l1 + l2
      (0.0, 2.0)
    """
    l1 = positive("planar_2r", "l1", l1)
    l2 = l1 if l2 is None else positive("planar_2r", "l2", l2)
    bx, by = (finite("planar_2r", "base", v) for v in base)
    B = np.eye(4)
    B[:2, 3] = bx, by
    links = tuple(Link(a=a, qlim=tuple(map(float, lim))) for a, lim in zip((l1, l2), qlim))
    return Arm(
        "2R",
        links,
        task="xy",
        base=tuple(map(tuple, B)),
        description=f"planar 2R arm, links {l1:g} m and {l2:g} m",
        named={"zero": (0.0, 0.0)} if all(ln.qlim[0] <= 0.0 <= ln.qlim[1] for ln in links) else {},
    )


def lab_arm(link: float = 9.0, height: float = 8.0) -> Arm:
    """The notes' 3-DOF lab arm (Niku, Example in sec. 5.9): a base ``height`` high and two
    ``link``-long links, in inches, pointing straight up at zero. θ1 turns the arm's plane
    from the y axis towards x (so ``θ1 = atan(Px / Py)``), θ2 tilts link 2 from the vertical
    and θ3 bends link 3 from link 2, both away from the base, as in the notes' table.
    """
    link = positive("lab_arm", "link", link)
    height = positive("lab_arm", "height", height)
    h = math.pi / 2
    links = (
        Link(d=height, alpha=h, offset=h, flip=True, qlim=(-math.pi, math.pi)),
        Link(a=link, offset=h, flip=True, qlim=(-h, h)),
        Link(a=link, flip=True, qlim=(0.0, math.radians(170.0))),
    )
    return Arm(
        "lab",
        links,
        task="xyz",
        units="inch",
        description=f"the notes' 3-DOF lab arm: base {height:g} in, links {link:g} in",
        named={"up": (0.0, 0.0, 0.0)},
    )


def puma560() -> Arm:
    """The Puma 560 of Corke's Robotics Toolbox (``models.DH.Puma560``: standard DH from
    Corke and Armstrong-Helouvry 1995, the pedestal folded into ``d1`` = 26.45 in), metres,
    with the Toolbox's joint limits and named configurations ``qz`` (zero, the 'L' pose),
    ``qr`` (ready, vertical) and ``qs`` (stretched along x). The Toolbox's ``qn`` (0, 45°,
    180°, 0, 45°, 0) is left out: its q3 lies outside the Toolbox's own limit of ±135°.
    Its task is the full pose."""
    deg, h = math.pi / 180, math.pi / 2
    rows = (
        (0.67183, 0.0, h, 160),
        (0.0, 0.4318, 0.0, 110),
        (0.15005, 0.0203, -h, 135),
        (0.4318, 0.0, h, 266),
        (0.0, 0.0, -h, 100),
        (0.0, 0.0, 0.0, 266),
    )
    links = tuple(Link(a=a, alpha=al, d=d, qlim=(-lim * deg, lim * deg)) for d, a, al, lim in rows)
    return Arm(
        "puma560",
        links,
        task="pose",
        description="Puma 560 (Corke's toolbox, standard DH)",
        named={"qz": (0.0,) * 6, "qr": (0, h, -h, 0, 0, 0), "qs": (0, 0, -h, 0, 0, 0)},
    )


#: The shipped models by name (each call builds a new :class:`Arm`).
MODELS = dict(zip(MODEL_NAMES, (planar_2r, lab_arm, puma560)))


def model(name: str) -> Arm:
    """A shipped arm by name: one of :data:`MODELS`."""
    if name not in MODELS:
        fail("arms.model", "name", f"one of {', '.join(MODELS)}", name)
    return MODELS[name]()
