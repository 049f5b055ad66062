"""The Gibson change model: ProcTHOR placement statistics translated to Gibson supports, relocations."""

from __future__ import annotations

import numpy as np
import pytest

from gibson_test_maps import write_map
from igv.sim.change import PlacementRules
from igv.sim.episodes import apply_relocations, generate_episodes, validate_episode
from igv.sim.geometry import box_bottom, box_footprint, box_top, points_in_polygon
from igv.sim.gibson import SUPPORT_CATEGORY, load_gibson
from igv.sim.gibson_change import (
    GIBSON_CHANGE_MODEL,
    GIBSON_TARGET_CATEGORIES,
    gibson_placement_rules,
    relocate_gibson,
    translate_rules,
)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    return load_gibson(write_map(tmp_path_factory.mktemp("gibson") / "maps.npz"), "Testhouse", 0)


def test_rules_pool_the_procthor_types_each_gibson_category_stands_for():
    procthor = PlacementRules(
        receptacles={
            "CounterTop": {
                "Cup": {"count": 2, "p": 0.5},
                "Mug": {"count": 1, "p": 0.25},
                "Apple": {"count": 1, "p": 0.25},
            },
            "Desk": {"Book": {"count": 4, "p": 1.0}},
            "Sofa": {"Book": {"count": 3, "p": 1.0}},
        },
        rooms={},
    )
    rules = translate_rules(procthor)
    # Furniture = CounterTop + Desk + ...: 8 objects placed on them, 3 of them cups or mugs, 4 books.
    assert rules.receptacle_weight(SUPPORT_CATEGORY, "Cup") == pytest.approx(3 / 8)
    assert rules.receptacle_weight(SUPPORT_CATEGORY, "Book") == pytest.approx(4 / 8)
    assert rules.receptacle_weight(SUPPORT_CATEGORY, "Vase") == 0.0
    assert rules.receptacle_weight("Sofa", "Book") == pytest.approx(1.0)
    assert rules.receptacle_weight("Bed", "Book") == 0.0  # no statistics for the type: not plausible


def test_bundled_rules_let_every_target_go_onto_unlabelled_furniture():
    rules = gibson_placement_rules()
    for category in GIBSON_TARGET_CATEGORIES:
        assert rules.receptacle_weight(SUPPORT_CATEGORY, category) > 0, category
    assert rules.receptacle_weight("Toilet", "Vase") == 0.0


def test_level_one_moves_every_target_onto_another_plausible_support(world):
    rules = gibson_placement_rules()
    for category in ("Vase", "Cup", "Book"):
        (inst,) = world.instances_of(category)
        world_t, moves = relocate_gibson(world, category, 1.0, seed=3)
        (move,) = moves
        assert move.instance_id == inst.id and move.from_parent == inst.parent and not move.distractor
        assert move.to_parent != inst.parent
        support = world.instance(move.to_parent)
        assert rules.receptacle_weight(support.category, category) > 0
        moved = world_t.instance(inst.id)
        assert moved.parent == support.id
        assert box_bottom(moved.box) == pytest.approx(box_top(support.box))
        assert points_in_polygon(box_footprint(support.box), box_footprint(moved.box)).all()


def test_relocation_is_seeded_and_level_zero_moves_nothing(world):
    a = relocate_gibson(world, "Cup", 1.0, seed=7)[1]
    b = relocate_gibson(world, "Cup", 1.0, seed=7)[1]
    assert [m.to_dict() for m in a] == [m.to_dict() for m in b]
    world_t, moves = relocate_gibson(world, "Cup", 0.0, seed=7)
    assert moves == []
    assert np.array_equal(world_t.instances_of("Cup")[0].box, world.instances_of("Cup")[0].box)


def test_episodes_on_a_gibson_world_are_valid(world):
    episodes = generate_episodes(
        [world],
        3,
        1.0,
        seed=0,
        categories=GIBSON_TARGET_CATEGORIES,
        model=GIBSON_CHANGE_MODEL,
        rules=gibson_placement_rules(),
    )
    for ep in episodes:
        assert ep.object_category in ("Vase", "Cup", "Book")
        assert ep.info["relocated_targets"] == 1 and ep.info["distractor_moves"] == 0
        world_t = apply_relocations(world, ep.relocations)
        assert validate_episode(world, world_t, ep) == pytest.approx(ep.info["geodesic_distance"], abs=1e-4)
