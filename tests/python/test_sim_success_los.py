"""Success needs line of sight to the object: to its centre or to the middle of its top face."""

import numpy as np

from igv.sim.geometry import make_box
from igv.sim.metrics import success_mask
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
