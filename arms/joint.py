r"""Joint-space trajectories: every profile of :mod:`navigation.timing`, one per joint.

Two ways of moving the joints between two configurations (Niku sec. 5.4, figures 5.4 and
5.5):

* **non-normalised**: every joint runs at its own limits (its maximum rate) and stops when it
  arrives, holding still while the slower joints finish;
* **normalised**: every joint starts and stops together: the slowest joint sets the duration
  and the others run the same profile, slower.

Profiles (:data:`JOINT_PROFILES`): ``linear`` (constant rate, the notes' example: it jumps to
speed), ``cubic``, ``quintic``, ``trapezoidal`` (LSPB) and ``scurve``. In minimum time each
joint's duration follows from its limits in closed form (the cubic peaks at 1.5 Δ/T in
velocity and 6 Δ/T² in acceleration; the quintic at 1.875 Δ/T and 10/√3 Δ/T²); give a
``duration`` instead for a normalised move of that length (the scurve is then the double S
with limits in proportion to each joint's distance, stretched in time to the duration).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import PPoly

from potnav.arms.names import JOINT_PROFILES
from potnav.navigation.timing import (
    Trajectory,
    cubic,
    linear,
    quintic,
    scurve,
    scurve_time,
    trapezoidal,
    trapezoidal_time,
)
from potnav.navigation.timing.topp import stretch
from potnav.navigation.timing.trajectory import check_finite, check_positive, merge_axes
from potnav.worlds.checks import ParameterError, boolean, one_of

__all__ = ["joint_trajectory", "profile_time"]

#: Peak |velocity| and |acceleration| of a rest-to-rest polynomial over Δ in T, as
#: (k_v, k_a) with v = k_v Δ / T and a = k_a Δ / T².
_PEAKS = {"cubic": (1.5, 6.0), "quintic": (1.875, 10.0 / math.sqrt(3.0))}


def _limits(n, profile, v_max, a_max, j_max):
    need = {
        "linear": ("v_max",),
        "cubic": ("v_max", "a_max"),
        "quintic": ("v_max", "a_max"),
        "trapezoidal": ("v_max", "a_max"),
        "scurve": ("v_max", "a_max", "j_max"),
    }[profile]
    given = {"v_max": v_max, "a_max": a_max, "j_max": j_max}
    out = {}
    for name in need:
        if given[name] is None:
            raise ParameterError(
                f"joint_trajectory: the {profile} profile in minimum time needs {', '.join(need)}"
            )
        out[name] = np.broadcast_to(
            check_positive("joint_trajectory", name, given[name]), (n,)
        ).astype(float)
    return out


def profile_time(profile: str, distance, *, v_max=None, a_max=None, j_max=None) -> np.ndarray:
    """The minimum duration of each axis' rest-to-rest ``profile`` over ``distance`` under its
    limits (closed forms)."""
    D = np.abs(np.atleast_1d(np.asarray(distance, float)))
    lim = _limits(len(D), profile, v_max, a_max, j_max)
    v = lim["v_max"]
    if profile == "linear":
        return D / v
    if profile in _PEAKS:
        kv, ka = _PEAKS[profile]
        return np.maximum(kv * D / v, np.sqrt(ka * D / lim["a_max"]))
    if profile == "trapezoidal":
        return trapezoidal_time(D, v, lim["a_max"])
    return np.array(
        [scurve_time(d, vi, ai, ji)[0] for d, vi, ai, ji in zip(D, v, lim["a_max"], lim["j_max"])]
    )


def _one(profile, q0, qf, T, lim):
    """One trajectory of every axis together, over ``T`` (or in minimum time when ``T`` is None)."""
    if profile == "linear":
        return linear(q0, qf, T) if T is not None else linear(q0, qf, v_max=lim["v_max"])
    if profile in ("cubic", "quintic"):
        return (cubic if profile == "cubic" else quintic)(q0, qf, T)
    if profile == "trapezoidal":
        return (
            trapezoidal(q0, qf, T)
            if T is not None
            else trapezoidal(q0, qf, v_max=lim["v_max"], a_max=lim["a_max"])
        )
    if T is None:
        return scurve(q0, qf, v_max=lim["v_max"], a_max=lim["a_max"], j_max=lim["j_max"])
    # By duration: the double S whose limits are proportional to each axis' distance (the
    # same duration for every axis), stretched in time to T.
    d = np.abs(qf - q0)
    unit = np.where(d > 0, d, 1.0)
    tr = scurve(q0, qf, v_max=unit, a_max=unit, j_max=unit)
    if tr.pp is None:
        return tr
    out = stretch(tr, T / tr.duration)
    out.info["profile"] = tr.info["profile"]
    return out


def _hold_to(pp: PPoly, T: float) -> PPoly:
    """A 1-axis ``PPoly`` extended by a constant piece (its end value) to time ``T``."""
    if pp.x[-1] >= T * (1 - 1e-12):
        return PPoly(pp.c, np.concatenate([pp.x[:-1], [T]]))
    end = np.zeros((pp.c.shape[0], 1))
    end[-1, 0] = pp(pp.x[-1])
    return PPoly(np.concatenate([pp.c, end], axis=1), np.concatenate([pp.x, [T]]))


def joint_trajectory(
    q0,
    qf,
    *,
    profile: str = "trapezoidal",
    normalised: bool = True,
    duration=None,
    v_max=None,
    a_max=None,
    j_max=None,
) -> Trajectory:
    """A joint trajectory from ``q0`` to ``qf`` (``[n_joints]``; radians, or degrees with the
    limits in degrees: timing does not care).

    Args:
      profile: one of :data:`JOINT_PROFILES`.
      normalised: all joints start and stop together (else each stops when it arrives).
      duration: the common duration, s (normalised only; else minimum time under the limits).
      v_max, a_max, j_max: per-joint limits (scalars or ``[n_joints]``), as the profile needs.

    Returns: a :class:`~navigation.timing.Trajectory`; ``info["arrival"]`` is each joint's
    arrival time and ``info["normalised"]`` the choice.

    Examples (the notes' figures 5.4 and 5.5, degrees, both joints at 10 deg/s):
      >>> tr = joint_trajectory([20, 30], [40, 80], profile="linear", normalised=False, v_max=10)
      >>> tr.sample([0, 1, 2, 3, 4, 5]).q.T.round(9).tolist()
      [[20.0, 30.0, 40.0, 40.0, 40.0, 40.0], [30.0, 40.0, 50.0, 60.0, 70.0, 80.0]]
      >>> tr = joint_trajectory([20, 30], [40, 80], profile="linear", v_max=10)
      >>> tr.sample([0, 1, 2, 3, 4, 5]).q[:, 0].round(9).tolist()
      [20.0, 24.0, 28.0, 32.0, 36.0, 40.0]
    """
    profile = one_of("joint_trajectory", "profile", profile, JOINT_PROFILES)
    normalised = boolean("joint_trajectory", "normalised", normalised)
    q0 = np.atleast_1d(check_finite("joint_trajectory", "q0", q0)).astype(float)
    qf = np.atleast_1d(check_finite("joint_trajectory", "qf", qf)).astype(float)
    if q0.ndim != 1 or q0.shape != qf.shape:
        raise ParameterError(
            f"joint_trajectory: q0 and qf must be [n_joints] of one shape, got "
            f"{q0.shape} and {qf.shape}"
        )
    n = len(q0)
    if duration is not None:
        if any(x is not None for x in (v_max, a_max, j_max)):
            raise ParameterError(
                "joint_trajectory: limits go with minimum time; with a duration "
                "the limits are not checked: give one or the other"
            )
        if not normalised:
            raise ParameterError(
                "joint_trajectory: a duration makes every joint move together: "
                "normalised=False runs each joint at its limits instead"
            )
        T = float(check_positive("joint_trajectory", "duration", duration))
        tr = _one(profile, q0, qf, T, {})
        tr.info.update(arrival=np.full(n, T), normalised=True)
        return tr
    lim = _limits(n, profile, v_max, a_max, j_max)
    t_axis = profile_time(profile, qf - q0, **{k: v for k, v in lim.items()})
    T = float(t_axis.max())
    if T == 0:
        return Trajectory(None, hold=q0, info={"arrival": t_axis, "normalised": normalised})
    if normalised:
        tr = (
            _one(profile, q0, qf, T, lim) if profile in _PEAKS else _one(profile, q0, qf, None, lim)
        )
    else:
        axes = []
        for i in range(n):
            if t_axis[i] == 0:
                axes.append(PPoly(np.array([[0.0], [q0[i]]]), np.array([0.0, T])))
                continue
            one = _one(
                profile,
                q0[i : i + 1],
                qf[i : i + 1],
                float(t_axis[i]) if profile in _PEAKS else None,
                {k: v[i : i + 1] for k, v in lim.items()},
            )
            axes.append(_hold_to(PPoly(one.pp.c[:, :, 0], one.pp.x), T))
        tr = merge_axes(axes)
    tr.info.update(arrival=t_axis if not normalised else np.full(n, T), normalised=normalised)
    if profile == "linear":
        tr.info["rest_ends"] = True
    return tr
