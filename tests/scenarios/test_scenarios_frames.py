"""highway-env axes -> ISO 8855 axes -> ego frame, and the box-contact test."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from scenarios.frames import (
    from_ego_frame,
    lateral_from_hw,
    pose_from_hw,
    position_to_hw,
    rate_from_hw,
    to_ego_frame,
    vector_from_hw,
    wrap_angle,
)
from scenarios.world import boxes_overlap


def test_highway_env_right_is_iso_right():
    # hw: y to the right of a vehicle heading +x, headings clockwise; ISO: y left, CCW.
    assert pose_from_hw(10.0, 4.0, 0.1) == (10.0, -4.0, -0.1)
    assert vector_from_hw(3.0, -1.0) == (3.0, 1.0)
    assert lateral_from_hw(0.5) == -0.5 and rate_from_hw(0.02) == -0.02


def test_ahead_is_positive_x_and_left_is_positive_y():
    origin, still = (0.0, 0.0, 0.0), (0.0, 0.0)
    # hw lane 0 is left of hw lane 1: its y is 4 m smaller.
    left = pose_from_hw(30.0, -4.0, 0.0)
    x, y, _, _, _ = to_ego_frame(origin, still, left[:2], still, left[2])
    assert x == pytest.approx(30.0) and y == pytest.approx(4.0)


def test_relative_velocity_is_object_minus_origin_rotated():
    # Ego heading 90 deg (ISO, facing +y), moving at 20 m/s; object 10 m in front at 15 m/s.
    h = math.pi / 2
    x, y, vx, vy, rel = to_ego_frame((0.0, 0.0, h), (0.0, 20.0), (0.0, 10.0), (0.0, 15.0), h)
    assert (x, y, vx, vy, rel) == pytest.approx((10.0, 0.0, -5.0, 0.0, 0.0), abs=1e-12)
    # The same object one lane to the ego's left (ISO -x when facing +y).
    x, y, *_ = to_ego_frame((0.0, 0.0, h), (0.0, 0.0), (-4.0, 10.0), (0.0, 0.0), h)
    assert (x, y) == pytest.approx((10.0, 4.0))


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-3, 3), st.floats(-3, 3))
def test_ego_frame_preserves_distances_and_range_rate(px, py, heading, obj_heading):
    origin, ov = (1.0, -2.0, heading), (20.0, 1.0)
    pos, vel = (px, py), (15.0, -2.0)
    x, y, vx, vy, _ = to_ego_frame(origin, ov, pos, vel, obj_heading)
    dx, dy = px - 1.0, py + 2.0
    assert math.hypot(x, y) == pytest.approx(math.hypot(dx, dy), abs=1e-9)
    if math.hypot(dx, dy) > 1e-3:
        world_rate = (dx * (vel[0] - ov[0]) + dy * (vel[1] - ov[1])) / math.hypot(dx, dy)
        assert (x * vx + y * vy) / math.hypot(x, y) == pytest.approx(world_rate, abs=1e-9)


@given(st.floats(-500, 500), st.floats(-500, 500), st.floats(-4, 4), st.floats(-200, 200),
       st.floats(-200, 200))
def test_from_ego_frame_inverts_to_ego_frame(ox, oy, heading, px, py):
    origin, still = (ox, oy, heading), (0.0, 0.0)
    x, y, *_ = to_ego_frame(origin, still, (px, py), still, 0.0)
    assert from_ego_frame(origin, (x, y)) == pytest.approx((px, py), abs=1e-9)
    back = to_ego_frame(origin, still, from_ego_frame(origin, (px, py)), still, 0.0)[:2]
    assert back == pytest.approx((px, py), abs=1e-9)


def test_position_to_hw_inverts_pose_from_hw():
    assert position_to_hw(*pose_from_hw(12.0, 4.0, 0.3)[:2]) == (12.0, 4.0)
    # One lane to the ego's left (ISO +y) is hw -y, the lane drawn above.
    assert position_to_hw(*from_ego_frame((0.0, 0.0, 0.0), (30.0, 4.0))) == (30.0, -4.0)


def test_wrap_angle_range():
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(0.25) == 0.25


@pytest.mark.parametrize(("b", "margin", "expected"), [
    ((4.0, 0.0, 0.0, 5.0, 2.0), 0.0, True),  # overlapping end to end
    ((5.0, 0.0, 0.0, 5.0, 2.0), 0.0, False),  # exactly touching
    ((5.0, 0.0, 0.0, 5.0, 2.0), 0.01, True),  # touching counts as contact with a margin
    ((5.02, 0.0, 0.0, 5.0, 2.0), 0.01, False),
    ((0.0, 4.0, 0.0, 5.0, 2.0), 0.01, False),  # the next lane
    ((0.0, 1.9, 0.0, 5.0, 2.0), 0.0, True),  # side swipe
    ((3.2, 3.2, math.pi / 4, 5.0, 2.0), 0.0, True),  # rear corner at (2.14, 0.72), inside
    ((4.5, 3.0, math.pi / 4, 5.0, 2.0), 0.0, False),  # separated only along its own axis
], ids=["overlap", "touching", "touching-margin", "gap", "next-lane", "side", "rotated-in",
        "rotated-out"])
def test_boxes_overlap(b, margin, expected):
    assert boxes_overlap((0.0, 0.0, 0.0, 5.0, 2.0), b, margin) is expected
