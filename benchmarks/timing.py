"""TOPP beside TOPP-RA, and sampling beside the Robotics Toolbox:
``python -m benchmarks.timing``.

For paths of 100 and 1,000 points (the issue's zig-zag, and seeded random walks with a
persistent heading), one run, a table: the wall time and the duration of
``time_parameterise(profile="topp")`` (TOPP-RA's passes with both-sided acceleration bounds,
grid refinement, an exact limit report) beside the ``toppra`` package used the standard
way on the same curves (its stock constraints on the grid it proposes; its limits hold at
grid points only), our exact peak |a| over a_max, and toppra's duration once its timing,
composed exactly as ours is, is stretched until the exact report holds ("exact").

Sampling (issue 31): ``Trajectory.sample`` of 1,000,000 times of a quintic (30 to 75 in
5 s, from 2/s to -1/s, rest in acceleration: all the Toolbox's ``quintic`` can set), its
construction included, beside the Robotics Toolbox's ``quintic`` (``roboticstoolbox``,
when installed; otherwise its algorithm transcribed below: the coefficients by ``lstsq``,
then three ``polyval``). The calls alternate, several times each; the table gives the
least and the median time (the machine's noise only ever adds time). Ours also returns the
jerk and checks its times; the Toolbox's evaluates the polynomial beyond [0, T].
"""

from __future__ import annotations

import time

import numpy as np

from potnav.navigation.timing import quintic, time_parameterise
from potnav.navigation.timing import topp as T

V, A = 0.8, 1.5


def zigzag(n):
    x = np.linspace(0, 4 * n / 400, n)
    return np.stack([x, 0.3 * np.sign(np.sin(9 * x)) * np.minimum(1, 5 * np.abs(np.sin(9 * x)))], 1)


def walk(n, seed):
    rng = np.random.default_rng(seed)
    heading = np.cumsum(rng.normal(scale=0.6, size=n - 1))
    step = rng.uniform(0.02, 1.0, n - 1)[:, None]
    return np.concatenate(
        [[[0.0, 0.0]], np.cumsum(step * np.stack([np.cos(heading), np.sin(heading)], 1), 0)]
    )


def toppra_stock(path):
    """(wall time, duration, duration made exact) of stock toppra on our curves and grid."""
    v, a = np.array([V, V]), np.array([A, A])
    t0 = time.perf_counter()
    d = T.toppra_duration(path, v, a)
    elapsed = time.perf_counter() - t0
    return elapsed, d, T.toppra_duration(path, v, a, exact=True)


SAMPLES = 1_000_000
QUINTIC = (30.0, 75.0, 5.0, 2.0, -1.0)  # q0, qf, T, qd0, qdf


def toolbox_quintic():
    """The Robotics Toolbox's ``quintic(q0, qf, t, qd0, qdf)`` and its name: the package's
    when it is installed, else its algorithm (``roboticstoolbox.tools.trajectory``)."""
    try:
        from roboticstoolbox import quintic

        def toolbox(q0, qf, t, qd0, qdf):
            tr = quintic(q0, qf, t, qd0, qdf)
            return tr.q, tr.qd, tr.qdd

        return toolbox, "roboticstoolbox"
    except ImportError:
        pass

    def quintic_func(q0, qf, T, qd0, qdf):
        X = [
            [0.0, 0.0, 0.0, 0.0, 0.0, 1.0],
            [T**5, T**4, T**3, T**2, T, 1],
            [0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            [5.0 * T**4, 4.0 * T**3, 3.0 * T**2, 2.0 * T, 1.0, 0.0],
            [0.0, 0.0, 0.0, 2.0, 0.0, 0.0],
            [20.0 * T**3, 12.0 * T**2, 6.0 * T, 2.0, 0.0, 0.0],
        ]
        coeffs, *_ = np.linalg.lstsq(np.array(X), np.r_[q0, qf, qd0, qdf, 0, 0], rcond=None)
        cd = np.polyder(coeffs)
        cdd = np.polyder(cd)
        return lambda x: (np.polyval(coeffs, x), np.polyval(cd, x), np.polyval(cdd, x))

    def quintic(q0, qf, t, qd0, qdf):
        t = np.asarray(t, float)
        return quintic_func(q0, qf, max(t), qd0, qdf)(t)

    return quintic, "the Toolbox's quintic, transcribed (roboticstoolbox is not installed)"


def ours_quintic(t):
    q0, qf, T, qd0, qdf = QUINTIC
    return quintic(q0, qf, T, v0=qd0, vf=qdf).sample(t)


def sampling_rows(repeats=9):
    t = np.linspace(0.0, QUINTIC[2], SAMPLES)
    theirs, name = toolbox_quintic()
    q0, qf, T, qd0, qdf = QUINTIC
    a, b = ours_quintic(t), theirs(q0, qf, t, qd0, qdf)
    for x, y in zip(a[:3], b):
        y = np.asarray(y, float).reshape(-1)
        assert np.max(np.abs(np.asarray(x).reshape(-1) - y)) <= 1e-9 * max(1.0, np.max(np.abs(y)))
    times = {"ours": [], "toolbox": []}
    for _ in range(repeats):
        s = time.perf_counter()
        ours_quintic(t)
        times["ours"].append(time.perf_counter() - s)
        s = time.perf_counter()
        theirs(q0, qf, t, qd0, qdf)
        times["toolbox"].append(time.perf_counter() - s)
    return times, name


def main():
    times, name = sampling_rows()
    print(f"Sampling {SAMPLES:,} times of a quintic (beside {name}):")
    print(f"{'':>30} {'least ms':>9} {'median ms':>10}")
    for key, label in (("ours", "Trajectory.sample"), ("toolbox", "Toolbox quintic")):
        ts = np.asarray(times[key]) * 1e3
        print(f"{label:>30} {ts.min():9.1f} {np.median(ts):10.1f}")
    print(f"{'toolbox / ours (least)':>30} {min(times['toolbox']) / min(times['ours']):9.2f}")
    print()
    rows = []
    for n in (100, 1000):
        for name, path in (("zigzag", zigzag(n)), ("walk", walk(n, 0))):
            t0 = time.perf_counter()
            tr = time_parameterise(path, v_max=V, a_max=A, profile="topp")
            ours = time.perf_counter() - t0
            peak = float(np.max(tr.limits().a / A))
            t_ra, d_ra, d_exact = toppra_stock(path)
            rows.append((n, name, ours, tr.duration, peak, t_ra, d_ra, d_exact))
    print(
        f"{'points':>6} {'path':>7} | {'topp s':>7} {'duration':>9} {'|a|/a_max':>9} | "
        f"{'toppra s':>8} {'duration':>9} {'exact':>9} | {'ratio':>6}"
    )
    for n, name, ours, d, pk, t_ra, d_ra, d_exact in rows:
        print(
            f"{n:>6} {name:>7} | {ours:7.2f} {d:9.2f} {pk:9.4f} | {t_ra:8.2f} {d_ra:9.2f} "
            f"{d_exact:9.2f} | {d / d_ra:6.3f}"
        )


if __name__ == "__main__":
    main()
