"""The replay's arrow frames, made for every frame at once (``frames_with_z``,
``sideways``), against the construction they stand for, written out row by row here: a
right-handed orthonormal frame whose z axis is the given direction, x from the helper axis
``e_x`` (``e_y`` when the direction is within acos(0.9) of ``e_x``)."""

from __future__ import annotations

import numpy as np
import pytest

from scara_pin.viz.replay_contacts import frame_with_z, frames_with_z, sideways


def _one_frame(origin: np.ndarray, z: np.ndarray) -> np.ndarray:
    z = z / np.sqrt(z @ z)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.array([helper[1] * z[2] - helper[2] * z[1], helper[2] * z[0] - helper[0] * z[2],
                  helper[0] * z[1] - helper[1] * z[0]])
    x = x / np.sqrt(x @ x)
    y = np.array([z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2],
                  z[0] * x[1] - z[1] * x[0]])
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, y, z, origin
    return T


@pytest.fixture
def directions() -> np.ndarray:
    rng = np.random.default_rng(7)
    z = rng.normal(size=(200, 3))
    # along and near the helper axis (the switch to e_y), and along the other axes
    z[:6] = [[1, 0, 0], [-1, 0, 0], [0.95, 0.1, 0.0], [0.85, 0.5, 0.0], [0, 0, 1], [0, 1, 0]]
    return z


def test_frames_are_the_row_by_row_construction(directions):
    origins = np.random.default_rng(8).normal(size=directions.shape)
    T = frames_with_z(origins, directions)
    assert T.shape == (len(directions), 4, 4)
    expected = np.stack([_one_frame(o, z) for o, z in zip(origins, directions, strict=True)])
    np.testing.assert_allclose(T, expected, rtol=0, atol=1e-15)
    R = T[:, :3, :3]
    np.testing.assert_allclose(R.transpose(0, 2, 1) @ R, np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    assert np.all(np.linalg.det(R) > 0.999)
    np.testing.assert_array_equal(frame_with_z(origins[3], directions[3]), T[3])


def test_sideways_is_normal_to_the_direction_and_the_view(directions):
    view = np.array([0.0, 0.0, 1.0])
    side = sideways(directions, view)
    np.testing.assert_allclose(np.linalg.norm(side, axis=1), 1.0, atol=1e-14)
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    np.testing.assert_allclose(np.einsum("ij,ij->i", side, unit), 0.0, atol=1e-14)
    along_view = np.all(directions[:, :2] == 0.0, axis=1)  # row [0, 0, 1]: parallel
    assert along_view.sum() == 1
    np.testing.assert_allclose(side[~along_view] @ view, 0.0, atol=1e-14)
    # parallel to the view: the frame's own x axis, as a single row gets it
    np.testing.assert_array_equal(side[along_view][0],
                                  frame_with_z(np.zeros(3), directions[along_view][0])[:3, 0])
