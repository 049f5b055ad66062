"""Success needs line of sight to the object: to one of its sight points (centre, top face, side faces)."""

import numpy as np

from igv.sim.geometry import make_box
from igv.sim.metrics import sight_points, success_mask
from sim_test_worlds import build_world

EYE = 0.88


def _world(blocker_top: float):
    vase = make_box(2.0, 1.0, 1.0, 0.2, 0.2, 0.4)  # centre at 1.0 m, top at 1.2 m
    # Half-way between the eye (at x = 1) and the vase: hides the centre; hides the top only if tall.
    blocker = make_box(1.45, 1.0, 0.5 * (0.6 + blocker_top), 0.05, 0.6, blocker_top - 0.6)
    return build_world([(0, 0, 4, 2)], [], [("Vase", vase, None), ("Table", blocker, None)])


def test_top_face_in_view_counts_when_the_centre_is_hidden():
    world = _world(blocker_top=0.97)
    vase = world.instances_of("Vase")[0]
    assert success_mask(world, [vase], np.array([[1.0, 1.0]]), EYE)[0]


def test_fully_hidden_object_does_not_count():
    world = _world(blocker_top=1.5)
    vase = world.instances_of("Vase")[0]
    assert not success_mask(world, [vase], np.array([[1.0, 1.0]]), EYE)[0]


def test_out_of_radius_does_not_count_even_in_view():
    world = _world(blocker_top=0.7)
    vase = world.instances_of("Vase")[0]
    assert success_mask(world, [vase], np.array([[1.0, 1.0]]), EYE)[0]
    assert not success_mask(world, [vase], np.array([[0.5, 1.0]]), EYE, radius=1.0)[0]


def _post_world(post_width: float):
    """A vase 0.3 m wide at x = 2 and, half-way to the eye at x = 1, a full-height post of the given width
    on the eye-centre line (a wall post of a scanned floor plan when it is one 5 cm cell)."""
    vase = make_box(2.0, 1.0, 1.0, 0.3, 0.3, 0.4)
    post = make_box(1.5, 1.0, 1.25, 0.05, post_width, 2.5)
    return build_world([(0, 0, 4, 2)], [], [("Vase", vase, None), ("Wall", post, None)])


def test_a_post_thinner_than_the_object_does_not_hide_it():
    world = _post_world(post_width=0.05)
    vase = world.instances_of("Vase")[0]
    eye = np.array([1.0, 1.0, EYE])
    # The post hides the centre and the top face's middle (the two points tested before)...
    assert not world.line_of_sight(eye, (2.0, 1.0, 1.0), vase.id)
    assert not world.line_of_sight(eye, (2.0, 1.0, 1.19), vase.id)
    # ...but the rest of the vase is in view, so a STOP here succeeds.
    assert success_mask(world, [vase], np.array([[1.0, 1.0]]), EYE)[0]


def test_a_post_wider_than_the_object_hides_it():
    world = _post_world(post_width=0.6)
    vase = world.instances_of("Vase")[0]
    assert not success_mask(world, [vase], np.array([[1.0, 1.0]]), EYE)[0]


def test_sight_points_lie_in_the_rotated_box():
    box = np.array([1.0, 2.0, 0.5, 0.4, 0.2, 0.3, 0.7])
    points = sight_points(box)
    c, s = np.cos(box[6]), np.sin(box[6])
    d = points[:, :2] - box[:2]
    local = np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])
    assert np.all(np.abs(local[:, 0]) < 0.2) and np.all(np.abs(local[:, 1]) < 0.1)
    assert np.all(np.abs(points[:, 2] - 0.5) < 0.15)
    assert np.isclose(points[:, 2].max(), 0.5 + 0.15 - 0.01)  # just under the top face
    assert np.allclose(points[0], [1.0, 2.0, 0.5])  # the centre comes first
