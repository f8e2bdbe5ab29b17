"""The truth trajectory: its rate integrates to its attitude, its specific force is physics."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from cberb_ros.model.errors import ParameterError
from cberb_ros.robot.quaternion import multiply, rotate
from cberb_ros.robot.trajectory import (
    STANDARD_GRAVITY_M_S2,
    STANDARD_SCRIPT,
    Segment,
    Trajectory,
    standard_trajectory,
)

REPO = Path(__file__).resolve().parents[2]


def test_script_fills_the_duration_and_holds_after_it() -> None:
    assert sum(f for f, *_ in STANDARD_SCRIPT) == pytest.approx(1.0)
    traj = standard_trajectory(20.0)
    assert traj.duration_s == pytest.approx(20.0)
    end = traj.at([20.0, 25.0, 1e6])
    assert_allclose(end.angular_velocity_rad_s, 0.0, atol=0.0)
    assert_allclose(end.orientation[1:], end.orientation[:1].repeat(2, axis=0), atol=1e-15)
    # Net: +90 deg then -180 deg of yaw, the climb and the roll undone: heading -90 deg.
    yaw = 2.0 * math.atan2(end.orientation[0, 3], end.orientation[0, 0])
    assert yaw == pytest.approx(-math.pi / 2, abs=1e-12)


def test_rate_integrates_to_the_attitude() -> None:
    """q' = q (0, omega) / 2 integrated by an adaptive RK45 reproduces the closed form."""
    traj = standard_trajectory(12.0)

    def rhs(t: float, q: np.ndarray) -> np.ndarray:
        omega = traj.at([t]).angular_velocity_rad_s[0]
        return 0.5 * multiply(q, np.concatenate(([0.0], omega)))

    times = np.linspace(0.0, 12.0, 241)
    sol = solve_ivp(
        rhs,
        (0.0, 12.0),
        traj.at([0.0]).orientation[0],
        t_eval=times,
        rtol=1e-10,
        atol=1e-12,
        max_step=0.01,
    )
    assert sol.success
    closed = traj.at(times).orientation
    assert_allclose(sol.y.T, closed, atol=1e-7)  # integrator tolerance, 12 s of turns


def test_specific_force_is_gravity_at_rest_and_follows_the_motion() -> None:
    rest = standard_trajectory(10.0).at([0.0])
    assert_allclose(rest.specific_force_m_s2[0], [0.0, 0.0, STANDARD_GRAVITY_M_S2], atol=1e-12)
    speed = 5.0
    traj = standard_trajectory(10.0, speed_m_s=speed)
    # Independent path: differentiate the world velocity q v_body q* numerically, then
    # f_body = q* (a_world + g up) q.
    t = np.linspace(0.5, 9.5, 181)
    h = 1e-5
    v = [rotate(traj.at(t + d).orientation, [speed, 0.0, 0.0]) for d in (-h, h)]
    a_world = (v[1] - v[0]) / (2 * h)
    q = traj.at(t).orientation
    up = np.array([0.0, 0.0, STANDARD_GRAVITY_M_S2])
    f_expected = rotate(q * np.array([1.0, -1.0, -1.0, -1.0]), a_world + up)
    assert_allclose(traj.at(t).specific_force_m_s2, f_expected, atol=1e-5)
    # The specific force's magnitude is g only when there is no centripetal term.
    assert np.ptp(np.linalg.norm(traj.at(t).specific_force_m_s2, axis=1)) > 0.1


def test_rate_is_continuous_and_zero_at_segment_boundaries() -> None:
    traj = Trajectory([Segment(2.0, "z", 1.0), Segment(1.0), Segment(3.0, "y", -0.5)])
    s = traj.at([0.0, 2.0, 3.0, 6.0])
    assert_allclose(s.angular_velocity_rad_s, 0.0, atol=1e-15)
    mid = traj.at([1.0])  # peak of the raised cosine: 2 angle / T
    assert_allclose(mid.angular_velocity_rad_s[0], [0.0, 0.0, 1.0], atol=1e-15)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"duration_s": 0.0},
        {"duration_s": 1.0, "axis": "w"},
        {"duration_s": 1.0, "angle_rad": 1.0},
        {"duration_s": math.nan},
    ],
)
def test_bad_segments_are_refused_with_the_value(kwargs: dict[str, object]) -> None:
    with pytest.raises(ParameterError, match="allowed"):
        Segment(**kwargs)  # type: ignore[arg-type]


def test_robot_core_imports_no_ros() -> None:
    code = (
        "import sys, cberb_ros.robot as r; r.standard_trajectory(1.0).at([0.5]);"
        "print(','.join(sorted(n for n in sys.modules if n.split('.')[0] in "
        "{'rclpy','sensor_msgs','geometry_msgs','imufusion'})))"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60, cwd=REPO
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
