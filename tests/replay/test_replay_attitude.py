"""Attitude quaternions (body FRD relative to NED -> ENU world) and the mesh they carry."""

import math

import numpy as np
import pytest

from flightcombat.jsbsim_env.geometry import body_dcm, nose_enu
from flightcombat.jsbsim_env.simulator import AircraftState
from flightcombat.replay.attitude import (
    ENU_FROM_NED,
    quat_enu_from_body,
    quat_multiply,
    quat_to_matrix,
)
from flightcombat.replay.mesh import aircraft_mesh, gun_cone_strips

DEG = math.pi / 180.0


def mesh_in_enu(roll, pitch, yaw, scale=1.0):
    mesh = aircraft_mesh((0, 0, 255, 255), scale)
    r = quat_to_matrix(quat_enu_from_body([roll], [pitch], [yaw]))[0]
    return mesh, mesh.vertices @ r.T


def test_matches_the_geometry_modules_dcm():
    """R_enu<-body = T @ DCM(ned->body)^T, against geometry.body_dcm (written independently)."""
    rng = np.random.default_rng(0)
    roll = rng.uniform(-math.pi, math.pi, 200)
    pitch = rng.uniform(-math.pi / 2, math.pi / 2, 200)
    yaw = rng.uniform(0.0, 2 * math.pi, 200)
    q = quat_enu_from_body(roll, pitch, yaw)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    assert (q[:, 3] >= 0).all()
    r = quat_to_matrix(q)
    for i in range(200):
        s = AircraftState(roll_rad=roll[i], pitch_rad=pitch[i], yaw_rad=yaw[i])
        dcm = np.array(body_dcm(s)).reshape(3, 3)
        np.testing.assert_allclose(r[i], ENU_FROM_NED @ dcm.T, atol=1e-12)
        np.testing.assert_allclose(r[i] @ [1.0, 0.0, 0.0], nose_enu(s), atol=1e-12)
        assert np.linalg.det(r[i]) == pytest.approx(1.0)


def test_heading_90_points_the_nose_east():
    mesh, v = mesh_in_enu(0.0, 0.0, 90 * DEG)
    nose = v[mesh.nose_index]
    np.testing.assert_allclose(nose / np.linalg.norm(nose), [1.0, 0.0, 0.0], atol=1e-12)


def test_heading_0_points_the_nose_north_and_the_fin_up():
    mesh, v = mesh_in_enu(0.0, 0.0, 0.0)
    nose = v[mesh.nose_index]
    np.testing.assert_allclose(nose / np.linalg.norm(nose), [0.0, 1.0, 0.0], atol=1e-12)
    fin_tip = v[np.argmin(mesh.vertices[:, 2])]  # the most "up" body point (z down)
    assert fin_tip[2] > 4.0  # the fin stands 4.2 m above the datum, pointing up in ENU
    right_wing_tip = v[np.argmax(mesh.vertices[:, 1])]
    assert right_wing_tip[0] > 4.0  # heading north, the right wing points east


def test_nose_up_pitch_points_the_nose_up():
    mesh, v = mesh_in_enu(0.0, 30 * DEG, 90 * DEG)
    nose = v[mesh.nose_index] / np.linalg.norm(v[mesh.nose_index])
    np.testing.assert_allclose(nose, [math.cos(30 * DEG), 0.0, math.sin(30 * DEG)], atol=1e-12)


def test_right_roll_puts_the_right_wing_down():
    mesh, v = mesh_in_enu(45 * DEG, 0.0, 0.0)
    right_wing_tip = v[np.argmax(mesh.vertices[:, 1])]
    assert right_wing_tip[2] < -3.0  # 4.7 m span * sin 45 below the datum


def test_quaternion_product_composes_rotations():
    a = quat_enu_from_body([0.3], [0.2], [1.0])[0]
    b = quat_enu_from_body([-0.5], [0.1], [2.0])[0]
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(a, b)),
                               quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-12)


def test_mesh_is_well_formed_and_scales():
    m1, m15 = aircraft_mesh((1, 2, 3, 255)), aircraft_mesh((1, 2, 3, 255), 15.0)
    assert m1.vertices.shape == m1.normals.shape == (3 * len(m1.triangles), 3)
    assert m1.colors.shape == (len(m1.vertices), 4) and m1.colors.dtype == np.uint8
    assert m1.triangles.max() == len(m1.vertices) - 1
    np.testing.assert_allclose(np.linalg.norm(m1.normals, axis=1), 1.0)
    length = m1.vertices[:, 0].max() - m1.vertices[:, 0].min()
    assert 14.0 < length < 17.0  # an F-16 is 15 m long
    np.testing.assert_allclose(m15.vertices, 15.0 * m1.vertices)


def test_gun_cone_follows_the_nose_and_the_envelope():
    strips = gun_cone_strips(2.0, 150.0, 1200.0)
    pts = np.concatenate(strips)
    assert pts[:, 0].min() == 0.0 and pts[:, 0].max() == pytest.approx(1200.0)
    radius = np.hypot(pts[:, 1], pts[:, 2])
    off_axis = np.degrees(np.arctan2(radius[pts[:, 0] > 0], pts[pts[:, 0] > 0, 0]))
    np.testing.assert_allclose(off_axis, 2.0, atol=1e-9)
