"""Arms: kinematics, IK labels, joint- and task-space trajectories against the notes' tables
(Niku figures 5.4-5.6; the 3-DOF lab arm of seed 004), in float64."""

import jax
import numpy as np
import pytest

from potnav import arms
from potnav.arms import IKStatus
from potnav.worlds.checks import ParameterError

D = np.radians


@pytest.fixture(autouse=True)
def x64():
    with jax.enable_x64(True):
        yield


@pytest.fixture(scope="module")
def models():
    return {name: arms.model(name) for name in arms.MODELS}


def _targets(arm, q):
    T = arms.end_pose(arm, q)
    return T[..., :2, 3] if arm.task == "xy" else (T[..., :3, 3] if arm.task == "xyz" else T)


# -- the notes' tables -----------------------------------------------------------------

NON_NORMALISED = [(20, 30), (30, 40), (40, 50), (40, 60), (40, 70), (40, 80)]  # figure 5.4
NORMALISED = [(20, 30), (24, 40), (28, 50), (32, 60), (36, 70), (40, 80)]  # figure 5.5
CARTESIAN = [(20, 30), (14, 55), (16, 69), (21, 77), (29, 81), (40, 80)]  # figure 5.6
LAB = [  # seed 004: Px, Py, Pz, θ1, θ2, θ3 (inches, degrees)
    (9, 6, 10, 56.3, 27.2, 104.7),
    (8.4, 5.9, 9.8, 54.9, 25.4, 109.2),
    (7.8, 5.8, 9.6, 53.4, 23.8, 113.6),
    (7.2, 5.7, 9.4, 51.6, 22.4, 117.9),
    (6.6, 5.6, 9.2, 49.7, 21.2, 121.9),
    (6, 5.5, 9, 47.5, 20.1, 125.8),
    (5.4, 5.4, 8.8, 45, 19.3, 129.5),
    (4.8, 5.3, 8.6, 42.2, 18.7, 133),
    (4.2, 5.2, 8.4, 38.9, 18.4, 136.3),
    (3.6, 5.1, 8.2, 35.2, 18.5, 139.4),
    (3, 5, 8, 31, 18.9, 142.2),
]


def test_figures_5_4_and_5_5_exactly():
    t = np.arange(6.0)
    tr = arms.joint_trajectory([20, 30], [40, 80], profile="linear", normalised=False, v_max=10)
    np.testing.assert_allclose(tr.sample(t).q, NON_NORMALISED, atol=1e-12)
    assert tr.info["arrival"].tolist() == [2.0, 5.0]
    tr = arms.joint_trajectory([20, 30], [40, 80], profile="linear", v_max=10)
    np.testing.assert_allclose(tr.sample(t).q, NORMALISED, atol=1e-12)
    # The notes' rates: 4 and 10 deg/s. Instant acceleration is reported, never within a limit.
    np.testing.assert_allclose(tr.limits().v, [4.0, 10.0], rtol=1e-12)
    assert not tr.limits().within(a_max=1e9) and len(tr.limits().jumps) == 4


def test_figure_5_6_within_a_degree():
    arm = arms.planar_2r()
    a, b = _targets(arm, D([[20, 30], [40, 80]]))
    tt = arms.task_trajectory(
        arm, [a, b], profile="linear", duration=5.0, samples=6, seed=D([20, 30])
    )
    assert tt.ok
    np.testing.assert_allclose(np.degrees(tt.q), CARTESIAN, atol=1.0)
    assert tt.deviation.max() < 1e-9
    # With so few segments the hand leaves the line between samples (the notes' remark).
    assert tt.deviation_between > 1e-3


def test_lab_arm_table_from_the_general_ik():
    lab = arms.lab_arm()
    rows = np.array(LAB, float)
    tt = arms.task_trajectory(
        lab, rows[[0, -1], :3], profile="linear", duration=1.0, samples=11, seed=D([50, 20, 100])
    )
    assert tt.ok
    np.testing.assert_allclose(tt.points, rows[:, :3], atol=1e-12)  # ten equal parts
    np.testing.assert_allclose(np.degrees(tt.q), rows[:, 3:], atol=0.1)
    # The notes' closed form, a separate cross-check of the same angles.
    px, py, pz = rows[:, :3].T
    t1 = np.arctan(px / py)
    c1 = np.cos(t1)
    t3 = np.arccos(((py / c1) ** 2 + (pz - 8) ** 2 - 162) / 162)
    t2 = np.arccos(
        (c1 * (pz - 8) * (1 + np.cos(t3)) + py * np.sin(t3)) / (18 * (1 + np.cos(t3)) * c1)
    )
    np.testing.assert_allclose(tt.q, np.stack([t1, t2, t3], 1), atol=1e-9)


def test_the_half_a_t_squared_division_is_the_trapezoidal_profile():
    """Seed 004: divide the line by x = ½at² until the cruise speed v = at, then evenly."""
    lab = arms.lab_arm()
    tt = arms.task_trajectory(
        lab,
        [[9, 6, 10], [3, 5, 8]],
        profile="trapezoidal",
        v_max=2.0,
        a_max=1.0,
        samples=41,
        seed=D([56, 27, 105]),
    )
    s = np.linalg.norm(tt.points - tt.points[0], axis=1)
    cruise = tt.times <= 2.0  # v/a = 2 s
    np.testing.assert_allclose(s[cruise], 0.5 * tt.times[cruise] ** 2, atol=1e-12)
    assert tt.ok and tt.deviation.max() < 1e-6


# -- kinematics -----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["2r", "lab", "puma560"])
def test_ik_round_trip_on_10000_random_poses(models, name):
    """FK(IK(FK(q))) = FK(q) to 1e-9 wherever IK says SOLVED, seeded near q; at least 98% of
    random reachable poses are solved, and the rest are labelled, never answered wrong."""
    arm = models[name]
    lo, hi = arm.qlim.T
    rng = np.random.default_rng(17)
    q = lo + (hi - lo) * rng.random((10_000, arm.n))
    target = _targets(arm, q)
    seed = np.clip(q + rng.normal(0, 0.3, q.shape), lo, hi)
    r = arms.inverse_kinematics(arm, target, seed, restarts=0)
    assert r.solved.mean() >= 0.98, np.bincount(r.status)
    back = _targets(arm, r.q[r.solved])  # the task: position (xy, xyz) or the whole pose
    np.testing.assert_allclose(back, target[r.solved], atol=1e-9 * arm.scale)
    assert not np.any(r.status == IKStatus.OUT_OF_REACH)  # every target is reachable
    assert np.all((r.q >= lo - 1e-12) & (r.q <= hi + 1e-12))


@pytest.mark.parametrize("name", ["2r", "puma560"])
def test_ik_answers_a_target_the_same_alone_and_in_a_batch(models, name):
    """Each target's restarts come from its own generator: in a batch of 300 FK-generated
    (reachable) targets, seeded at the middle of the limits, every label and answer (of every
    fifth, checked) equals the one for that target alone. (Before, restarts were drawn per batch: a reachable 2R
    target was JOINT_LIMIT in the batch and SOLVED alone.) With the second round of
    restarts at least 98% of the Puma's targets are solved (272 of 300 before, 297 now)."""
    arm = models[name]
    lo, hi = arm.qlim.T
    q = lo + (hi - lo) * np.random.default_rng(0).random((300, arm.n))
    target = _targets(arm, q)
    r = arms.inverse_kinematics(arm, target)
    assert r.solved.mean() >= 0.98, np.bincount(r.status)
    for i in range(0, 300, 5):
        one = arms.inverse_kinematics(arm, target[i : i + 1])
        assert one.status[0] == r.status[i], i
        np.testing.assert_allclose(one.q[0], r.q[i], atol=1e-12)


def test_ik_refuses_a_reflection_as_a_target(models):
    T = np.eye(4)
    T[2, 2] = -1.0  # orthonormal, determinant -1
    with pytest.raises(ParameterError, match="determinant"):
        arms.inverse_kinematics(models["puma560"], T)


@pytest.mark.parametrize("name", ["2r", "lab", "puma560"])
def test_jacobian_against_central_differences(models, name):
    arm = models[name]
    rng = np.random.default_rng(3)
    lo, hi = arm.qlim.T
    h = 1e-6
    for q in lo + (hi - lo) * rng.random((5, arm.n)):
        J = arms.jacobian(arm, q, geometric=True)
        num = np.zeros_like(J)
        for k in range(arm.n):
            dq = np.zeros(arm.n)
            dq[k] = h
            Tp, Tm = arms.end_pose(arm, q + dq), arms.end_pose(arm, q - dq)
            num[:3, k] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ arms.end_pose(arm, q)[:3, :3].T
            num[3:, k] = W[2, 1], W[0, 2], W[1, 0]
        np.testing.assert_allclose(J, num, atol=1e-7 * max(1.0, arm.scale))


def test_puma_wrist_centre_closed_form():
    """The Puma's wrist centre (frame 6, d6 = 0) in closed form: in the arm's plane
    x = a2 c2 + a3 c23 - d4 s23, z = d1 + a2 s2 + a3 s23 + d4 c23, y = -d3, turned by q1;
    the wrist joints do not move it. At qn the hand points along x (the Toolbox's qn pose)."""
    p = arms.puma560()
    rng = np.random.default_rng(5)
    lo, hi = p.qlim.T
    q = lo + (hi - lo) * rng.random((20, 6))
    d1, a2, d3, a3, d4 = 0.67183, 0.4318, 0.15005, 0.0203, 0.4318
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    c23, s23 = np.cos(q[:, 1] + q[:, 2]), np.sin(q[:, 1] + q[:, 2])
    x, y, z = a2 * c2 + a3 * c23 - d4 * s23, -d3 * np.ones(20), d1 + a2 * s2 + a3 * s23 + d4 * c23
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    want = np.stack([c1 * x - s1 * y, s1 * x + c1 * y, z], 1)
    np.testing.assert_allclose(arms.end_pose(p, q)[:, :3, 3], want, atol=1e-12)
    T = arms.end_pose(p, [0.0, np.pi / 4, np.pi, 0.0, np.pi / 4, 0.0])  # the Toolbox's qn
    np.testing.assert_allclose(T[:3, :3], [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)


def test_ik_labels(models):
    arm = models["2r"]
    r = arms.inverse_kinematics(arm, [[2.5, 0.0], [0.0, 0.0], [1.0, 1.0]], seed=[0.3, 0.5])
    assert r.status.tolist() == [IKStatus.OUT_OF_REACH, IKStatus.SOLVED, IKStatus.SOLVED]
    hole = arms.planar_2r(1.0, 0.4)
    assert (
        arms.inverse_kinematics(hole, [0.3, 0.0]).status == IKStatus.OUT_OF_REACH
    )  # inside |l1 - l2|
    # A target that needs the elbow beyond its limit.
    tight = arms.planar_2r(qlim=((-np.pi, np.pi), (0.0, np.pi / 2)))
    r = arms.inverse_kinematics(tight, [0.3, 0.2], seed=[0.0, 1.0])
    assert r.status == IKStatus.JOINT_LIMIT
    # Starting straight out, aiming inward along the arm: the Jacobian has lost the radial row.
    r = arms.inverse_kinematics(arm, [1.0, 0.0], seed=[0.0, 0.0], restarts=0)
    assert r.status == IKStatus.SINGULAR
    for name in ("lab", "puma560"):
        far = models[name].reach[0] + [0, 0, 2.0 * models[name].reach[2]]
        tgt = far if name == "lab" else arms.target_pose(far)
        assert arms.inverse_kinematics(models[name], tgt).status == IKStatus.OUT_OF_REACH


def test_ik_picks_the_branch_nearest_the_seed(models):
    arm = models["2r"]
    target = _targets(arm, D([20, 30]))
    up = arms.inverse_kinematics(arm, target, seed=D([25, 20]))
    down = arms.inverse_kinematics(arm, target, seed=D([50, -30]))
    np.testing.assert_allclose(np.degrees(up.q), [20, 30], atol=1e-9)
    np.testing.assert_allclose(np.degrees(down.q), [50, -30], atol=1e-9)


# -- task-space problems --------------------------------------------------------------


def test_task_space_lines_stay_on_the_line_and_problems_are_labelled(models):
    arm = models["2r"]
    ok = arms.task_trajectory(
        arm, [[-1.0, 0.3], [1.0, 0.3]], v_max=0.5, a_max=1.0, samples=41, seed=[2.0, -1.0]
    )
    assert ok.ok and ok.deviation.max() < 1e-6 and ok.joint is not None
    # Through the singular centre of the equal-link arm: singular there, then the branch jumps.
    centre = arms.task_trajectory(
        arm, [[-1.0, 0.0], [1.0, 0.0]], v_max=0.5, a_max=1.0, samples=41, seed=[2.0, -1.0]
    )
    assert {"singular", "branch_jump"} <= centre.kinds()
    # Out through the outer boundary (r = 2): singular at the boundary, out of reach past it.
    out = arms.task_trajectory(
        arm, [[1.5, 0.0], [2.5, 0.0]], v_max=0.5, a_max=1.0, samples=41, seed=[0.3, 0.5]
    )
    assert {"singular", "out_of_reach"} <= out.kinds() and out.joint is None
    first = min(p.index for p in out.problems if p.kind == "out_of_reach")
    assert np.linalg.norm(out.points[first]) > 2.0 >= np.linalg.norm(out.points[first - 1])
    solved = out.status == IKStatus.SOLVED
    assert out.deviation[solved].max() < 1e-6
    # Through the hole of an arm with unequal links.
    hole = arms.task_trajectory(
        arms.planar_2r(1.0, 0.5),
        [[-1.0, 0.1], [1.0, 0.1]],
        v_max=0.5,
        a_max=1.0,
        samples=41,
        seed=[2.0, -1.0],
    )
    assert "out_of_reach" in hole.kinds()
    # Joint limits and joint rates.
    tight = arms.planar_2r(qlim=((-np.pi, np.pi), (0.2, 2.5)))
    lim = arms.task_trajectory(
        tight, [[1.8, 0.2], [0.3, 0.2]], v_max=0.5, a_max=1.0, samples=41, seed=[0.0, 0.8]
    )
    assert "joint_limit" in lim.kinds()
    fast = arms.task_trajectory(
        arm,
        [[1.9, -0.3], [1.9, 0.3]],
        v_max=2.0,
        a_max=4.0,
        samples=41,
        seed=[0.0, 0.5],
        joint_v_max=0.5,
    )
    assert "joint_rate" in fast.kinds()


def test_a_line_through_the_hole_between_samples_is_out_of_reach_at_the_time_it_enters():
    """The issue's case: both samples of the 2R (1, 0.5) line y = 0.3 are reachable, but the
    line passes at r = 0.3 inside r_min = 0.5 between them (before: ok, no problem). It
    enters the hole at x = -0.4, t = 0.2 s on the linear profile (1 m in 2 s); the hand
    leaves the line between the samples too (0.27 m, over the 7.5 cm tolerance). With
    wayframes, a bend at a wayframe between two samples is a vertex of the path checked."""
    arm = arms.planar_2r(1.0, 0.5)
    tt = arms.task_trajectory(
        arm, [[-0.5, 0.3], [0.5, 0.3]], samples=2, profile="linear", duration=2.0
    )
    assert not tt.ok and tt.kinds() == {"out_of_reach", "deviation"}
    hole = [p for p in tt.problems if p.kind == "out_of_reach"]
    assert len(hole) == 1 and hole[0].index == 0 and hole[0].t == pytest.approx(0.2, abs=1e-9)
    assert tt.deviation_between == pytest.approx(0.267, abs=1e-3)
    # Six samples: the hole's entry at 0.2 s comes before the first unreachable sample (0.4 s).
    six = arms.task_trajectory(
        arm, [[-0.5, 0.3], [0.5, 0.3]], samples=6, profile="linear", duration=2.0
    )
    first = min(six.problems, key=lambda p: p.t)
    assert first.kind == "out_of_reach" and first.t == pytest.approx(0.2, abs=1e-9)
    # A bend through the hole between two samples: (-0.6, 0) -> (0, 0.35) -> (0.6, 0), 2 samples.
    bend = arms.task_trajectory(
        arm, [[-0.6, 0.0], [0.0, 0.35], [0.6, 0.0]], samples=2, profile="linear", duration=2.0
    )
    assert "out_of_reach" in bend.kinds()
    # A line clear of the hole keeps to it and has no problem.
    clear = arms.task_trajectory(
        arm, [[-1.2, 0.6], [1.2, 0.6]], samples=41, profile="linear", duration=2.0, seed=[2.0, -1.0]
    )
    assert clear.ok and clear.deviation_between < 0.05 * arm.scale


def test_puma_line_with_orientation(models):
    p = models["puma560"]
    q0 = D([0.0, 45.0, -60.0, 0.0, -30.0, 0.0])
    T0 = arms.end_pose(p, q0)
    from scipy.spatial.transform import Rotation

    r0 = Rotation.from_matrix(T0[:3, :3]).as_rotvec()
    r1 = (Rotation.from_rotvec([0.3, 0.0, 0.2]) * Rotation.from_rotvec(r0)).as_rotvec()
    tt = arms.task_trajectory(
        p,
        [T0[:3, 3], T0[:3, 3] + [0.0, 0.3, -0.2]],
        rotvecs=[r0, r1],
        v_max=0.2,
        a_max=0.5,
        seed=q0,
        joint_v_max=2.0,
    )
    assert tt.ok
    back = arms.end_pose(p, tt.q)
    np.testing.assert_allclose(back[:, :3, 3], tt.poses[:, :3, 3], atol=1e-9)
    ang = Rotation.from_matrix(
        np.einsum("nji,njk->nik", tt.poses[:, :3, :3], back[:, :3, :3])
    ).magnitude()
    assert ang.max() < 1e-9
    np.testing.assert_allclose(
        Rotation.from_matrix(tt.poses[-1, :3, :3]).as_rotvec(), r1, atol=1e-12
    )
    assert tt.joint.limits().within(v_max=2.0)


@pytest.mark.parametrize("profile", arms.JOINT_PROFILES)
def test_every_profile_per_joint(profile):
    lim = dict(v_max=[1.0, 2.0, 0.5], a_max=[2.0, 1.0, 1.0], j_max=[5.0, 5.0, 5.0])
    q0, qf = np.array([0.0, 1.0, -0.5]), np.array([1.0, -1.0, 0.5])
    for normalised in (True, False):
        tr = arms.joint_trajectory(q0, qf, profile=profile, normalised=normalised, **lim)
        s = tr.sample([0.0, tr.duration])
        np.testing.assert_allclose(s.q, [q0, qf], atol=1e-12)
        rep = tr.limits()
        v_ok = rep.v <= np.array(lim["v_max"]) * (1 + 1e-9)
        assert v_ok.all(), (profile, normalised, rep.v)
        if profile != "linear":
            assert rep.within(a_max=lim["a_max"]), (profile, normalised, rep.a)
        if normalised:  # by duration too: every axis arrives at T, at rest
            byd = arms.joint_trajectory(q0, qf, profile=profile, duration=3.0)
            smp = byd.sample([0.0, 3.0])
            np.testing.assert_allclose(smp.q, [q0, qf], atol=1e-12)
            if profile == "linear":  # at speed from start to end: the jumps are reported
                assert {(jp.order, jp.t) for jp in byd.limits().jumps} == {(1, 0.0), (1, 3.0)}
            else:
                np.testing.assert_allclose(smp.qd, 0.0, atol=1e-12)
            assert byd.duration == pytest.approx(3.0, rel=1e-12)
        arrival = tr.info["arrival"]
        if normalised:
            assert np.allclose(arrival, tr.duration)
        else:  # each joint stops when it arrives, and holds still
            for k in range(3):
                later = tr.sample(np.linspace(arrival[k], tr.duration, 7))
                np.testing.assert_allclose(later.q[:, k], qf[k], atol=1e-12)
            assert arrival.min() < tr.duration


def test_bad_input():
    arm = arms.planar_2r()
    with pytest.raises(ParameterError, match="q must be joint angles"):
        arms.forward_kinematics(arm, [0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="target must be positions"):
        arms.inverse_kinematics(arm, [1.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="must be finite"):
        arms.inverse_kinematics(arm, [np.nan, 0.0])
    with pytest.raises(ParameterError, match="4x4 poses"):
        arms.inverse_kinematics(arms.puma560(), [0.5, 0.0, 0.5])
    with pytest.raises(ParameterError, match="l1 must be positive"):
        arms.planar_2r(0.0)
    with pytest.raises(ParameterError, match="name must be one of"):
        arms.model("scara")
    with pytest.raises(ParameterError, match="profile must be one of"):
        arms.joint_trajectory([0], [1], profile="cosine", v_max=1)
    with pytest.raises(ParameterError, match="needs v_max, a_max"):
        arms.joint_trajectory([0], [1], profile="trapezoidal", v_max=1)
    with pytest.raises(ParameterError, match="normalised=False"):
        arms.joint_trajectory([0], [1], duration=2.0, normalised=False)
    with pytest.raises(ParameterError, match="waypoints must be"):
        arms.task_trajectory(arm, [[1.0, 0.0]], duration=1.0)
    with pytest.raises(ParameterError, match="are the same"):
        arms.task_trajectory(arm, [[1.0, 0.0], [1.0, 0.0]], duration=1.0)
    with pytest.raises(ParameterError, match="rotvecs need a pose arm"):
        arms.task_trajectory(
            arm, [[1.0, 0.0], [1.0, 0.5]], rotvecs=[[0, 0, 0], [0, 0, 1]], duration=1.0
        )
    with pytest.raises(ParameterError, match="qlim must be"):
        arms.Arm("bad", (arms.Link(a=1.0, qlim=(1.0, -1.0)),), task="xy")
    with pytest.raises(ParameterError, match="qlim must be"):
        arms.Arm("bad", (arms.Link(a=1.0, qlim=(1.0,)),), task="xy")
    with pytest.raises(
        ParameterError, match=r"named\['up'\] must be 1 joint angles within the limits"
    ):
        arms.Arm("bad", (arms.Link(a=1.0, qlim=(-1.0, 1.0)),), task="xy", named={"up": (2.0,)})
    tilted = np.eye(4)
    tilted[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    with pytest.raises(ParameterError, match="may only turn about z"):
        arms.Arm("bad", (arms.Link(a=1.0),), task="xy", base=tuple(map(tuple, tilted)))
    with pytest.raises(ParameterError, match="seed must be within the joint limits"):
        arms.inverse_kinematics(arm, [1.0, 1.0], seed=[4.0, 0.0])
    with pytest.raises(ParameterError, match="limits go with minimum time"):
        arms.joint_trajectory([0], [1], profile="cubic", duration=2.0, v_max=1.0)


def test_wayframes_are_visited_in_turn():
    """Via wayframes: each leg runs its profile rest to rest, so the hand is at each
    wayframe, at rest, when its leg ends; and the line between them is kept."""
    arm = arms.planar_2r()
    W = np.array([[1.2, 0.3], [0.8, 1.0], [-0.4, 1.2], [-1.0, 0.5]])
    tt = arms.task_trajectory(
        arm, W, profile="quintic", v_max=0.5, a_max=1.0, samples=301, seed=[0.0, 1.0]
    )
    assert tt.ok and tt.deviation.max() < 1e-6
    ends = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(W, axis=0), axis=1))])
    s = tt.path.sample(tt.times)
    for k, L in enumerate(ends):
        i = int(np.argmin(np.abs(s.q[:, 0] - L)))
        np.testing.assert_allclose(tt.points[i], W[k], atol=2e-3)
    # The hand stops at every wayframe: the path speed vanishes at the legs' ends.
    at = tt.path.sample(tt.path.knots)
    at_wayframe = np.isclose(at.q[:, 0][:, None], ends[None, :], atol=1e-12).any(1)
    assert at_wayframe.sum() == len(W)
    np.testing.assert_allclose(at.qd[at_wayframe, 0], 0.0, atol=1e-12)


def test_linear_rest_jumps_survive_concatenation():
    """Two linear legs joined: the jumps from rest, between the legs and back to rest are all
    reported (left minus right), so the joined path is never within an acceleration limit."""
    from potnav.navigation.timing import concatenate, linear

    tr = concatenate([linear(0.0, 1.0, 1.0), linear(1.0, 3.0, 1.0)], velocity_jumps=True)
    jumps = sorted((jp.t, jp.size) for jp in tr.limits().jumps)
    assert jumps == [(0.0, -1.0), (1.0, -1.0), (2.0, 2.0)]
    assert not tr.limits().within(a_max=1e9) and tr.limits().within(v_max=2.0)
