"""The Pymunk 2R arm: computed torque tracks joint trajectories; contacts are reported."""

import numpy as np
import pytest

from potnav import arms
from potnav.envs.arm import ArmParams, PymunkArm, execute_arm
from potnav.worlds.checks import ParameterError


def test_tracks_every_profile_in_free_space():
    arm = arms.planar_2r(1.0, 0.8, base=(5.0, 5.0))
    for profile in ("cubic", "quintic", "trapezoidal", "scurve"):
        tr = arms.joint_trajectory(
            [0.0, 0.3], [1.5, -1.0], profile=profile, v_max=1.5, a_max=3.0, j_max=20.0
        )
        ex = execute_arm("open", arm, tr)
        assert ex.max_error < 2e-3, (profile, ex.max_error)
        assert ex.final_error < 1e-5 and not ex.collided and ex.saturated == 0
        # The hand follows FK of the joints to the same order.
        assert ex.max_hand_error < 2 * 1.8 * 2e-3


def test_model_matches_pymunk():
    """M(q) q̈ + C q̇ = τ: the accelerations Pymunk produces from a torque are the model's."""
    arm = arms.planar_2r(1.0, 0.7, base=(5.0, 5.0))
    sim = PymunkArm("open", arm, (0.4, 1.1), ArmParams(substeps=100, dt=1e-3))
    sim.set_state((0.4, 1.1), (0.5, -0.8))
    tau = np.array([3.0, -1.0])
    q, qd = sim.q, sim.qd
    M, C = sim.model(q, qd)
    qdd = np.linalg.solve(M, tau - C)
    sim.step(tau)
    np.testing.assert_allclose((sim.qd - qd) / 1e-3, qdd, rtol=2e-2, atol=5e-2)


def test_contacts_with_the_post_are_reported():
    w, arm, start, _ = arms.arm_world("arm_post")
    # Straight in joint space to the elbow-up solution, which puts the elbow in the post.
    tr = arms.joint_trajectory(
        start, np.radians([126.87, 90.0]), profile="quintic", v_max=1.0, a_max=2.0
    )
    ex = execute_arm(w, arm, tr)
    assert ex.collided and {c.obstacle for c in ex.contacts} == {"post"}
    assert ex.max_error > 0.05  # the post stops the arm
    c = ex.contacts[0]
    assert 0 < c.depth < 0.05
    assert np.hypot(c.position[0] + 0.55, c.position[1] - 0.85) < 0.25 + 0.06
    # The other way round, under the shoulder, to the elbow-down solution: no contact.
    ok = arms.joint_trajectory(
        start, np.radians([-143.13, -90.0]), profile="quintic", v_max=1.0, a_max=2.0
    )
    assert not execute_arm(w, arm, ok).collided


def test_bad_input():
    arm = arms.planar_2r()
    tr = arms.joint_trajectory([0.0], [1.0], profile="cubic", v_max=1.0, a_max=1.0)
    with pytest.raises(ParameterError, match="2 axes"):
        execute_arm("open", arm, tr)
    with pytest.raises(ParameterError, match="planar 2R"):
        PymunkArm("open", arms.lab_arm(), (0, 0, 0))
    from potnav import worlds

    thin = worlds.load("open").replace(robot_radius=0.0)
    with pytest.raises(ParameterError, match="must be positive"):
        PymunkArm(thin, arm, (0.0, 0.0))
    with pytest.raises(ParameterError, match="masses"):
        ArmParams(masses=(1.0,)).validate()
    with pytest.raises(ParameterError, match="kp must be"):
        execute_arm(
            "open",
            arm,
            arms.joint_trajectory([0.0, 0], [1.0, 0], profile="cubic", v_max=1.0, a_max=1.0),
            kp=-1,
        )
