"""Temporal change: relocation levels, plausible destinations, determinism, calibration."""

from __future__ import annotations

import json

import numpy as np
import pytest

from igv.sim.calibration import rearrangement_statistics
from igv.sim.change import (
    ChangeModel,
    PlacementRules,
    load_calibration,
    movable_instances,
    relocate,
    relocate_house,
    relocation_count,
)
from igv.sim.geometry import box_footprint, footprints_overlap, points_in_polygon
from igv.sim.procthor import load_procthor
from sim_test_worlds import shared_data

REARRANGEMENT = shared_data() / "rearrangement"


@pytest.fixture(scope="module")
def house():
    return load_procthor(index=0)


def _category_with_many(world, minimum=2):
    counts = {
        c: len(movable_instances(world, c)) for c in ("Book", "Vase", "Statue", "CellPhone", "RemoteControl")
    }
    return max(counts, key=counts.get)


def test_relocation_count_rounds_half_up():
    assert [relocation_count(level, 3) for level in (0.0, 0.5, 1.0)] == [0, 2, 3]
    assert relocation_count(0.5, 1) == 1
    with pytest.raises(ValueError, match="relocation level"):
        relocation_count(1.5, 3)


def test_level_zero_moves_no_target_and_level_one_moves_all(house):
    category = _category_with_many(house)
    movable = movable_instances(house, category)
    _, moves = relocate(house, category, 0.0, seed=1, model=ChangeModel(distractors=False))
    assert moves == []
    world_t, moves = relocate(house, category, 1.0, seed=1, model=ChangeModel(distractors=False))
    assert sorted(m.instance_id for m in moves) == sorted(i.id for i in movable)
    rules = PlacementRules.load()
    for m in moves:
        inst = world_t.instance(m.instance_id)
        parent = world_t.instance(inst.parent)
        assert inst.parent != m.from_parent  # another receptacle
        assert rules.receptacle_weight(parent.category, category) > 0
        # Rests on the receptacle's top, footprint on it, no overlap with other objects resting there.
        assert inst.box[2] - 0.5 * inst.box[5] == pytest.approx(parent.box[2] + 0.5 * parent.box[5])
        assert points_in_polygon(box_footprint(parent.box), box_footprint(inst.box)).all()
        siblings = [s for s in world_t.children_of(parent.id) if s.id != inst.id]
        assert not any(footprints_overlap(inst.box, s.box) for s in siblings)
        assert inst.room == parent.room
    # The prior snapshot is untouched.
    assert all(house.instance(m.instance_id).parent == m.from_parent for m in moves)


HOUSE_CATEGORIES = ("Book", "Vase", "Statue", "CellPhone", "RemoteControl", "HousePlant", "Laptop")


def _movable_of(world, categories):
    return sorted(i.id for c in categories for i in movable_instances(world, c))


def test_a_day_of_change_moves_each_instance_with_the_level_probability(house):
    movable = _movable_of(house, HOUSE_CATEGORIES)
    assert len(movable) >= 3
    still = ChangeModel(distractors=False)
    assert relocate_house(house, HOUSE_CATEGORIES, 0.0, seed=1, model=still)[1] == []
    everything = relocate_house(house, HOUSE_CATEGORIES, 1.0, seed=1, model=still)[1]
    assert sorted(m.instance_id for m in everything) == movable
    # Level 0.5: each instance is a fair coin, so over 60 seeds the moved fraction is 0.5 within 4 sigma
    # of a binomial, and every instance both moves and stays in some day (relocate would always move a
    # category's single instance at 0.5, since round-half-up of 0.5 * 1 is 1).
    days = 60
    moved = [
        {m.instance_id for m in relocate_house(house, HOUSE_CATEGORIES, 0.5, s, still)[1]}
        for s in range(days)
    ]
    trials = days * len(movable)
    fraction = sum(len(d) for d in moved) / trials
    assert abs(fraction - 0.5) <= 4 * np.sqrt(0.25 / trials)
    assert all(0 < sum(i in d for d in moved) < days for i in movable)
    with pytest.raises(ValueError, match="relocation level"):
        relocate_house(house, HOUSE_CATEGORIES, -0.1, seed=1)


def test_a_day_of_change_is_seeded_and_its_distractors_are_other_categories(house):
    a = relocate_house(house, HOUSE_CATEGORIES, 0.5, seed=11)[1]
    assert [m.to_dict() for m in a] == [
        m.to_dict() for m in relocate_house(house, HOUSE_CATEGORIES, 0.5, 11)[1]
    ]
    assert all(m.category in HOUSE_CATEGORIES for m in a if not m.distractor)
    assert all(m.category not in HOUSE_CATEGORIES for m in a if m.distractor)


def test_same_seed_same_world_and_rooms_follow_p_other_room(house):
    category = _category_with_many(house)
    a = relocate(house, category, 1.0, seed=7)[1]
    b = relocate(house, category, 1.0, seed=7)[1]
    assert [m.to_dict() for m in a] == [m.to_dict() for m in b]
    assert [m.to_dict() for m in a] != [m.to_dict() for m in relocate(house, category, 1.0, seed=8)[1]]
    for p, same in ((0.0, True), (1.0, False)):
        moves = relocate(house, category, 1.0, seed=3, model=ChangeModel(p_other_room=p, distractors=False))[
            1
        ]
        assert moves and all((m.to_room == m.from_room) == same for m in moves)


def test_distractors_move_in_their_room_and_skip_the_target_category(house):
    category = _category_with_many(house)
    counts = []
    for seed in range(20):
        moves = relocate(house, category, 0.0, seed=seed)[1]
        assert all(m.distractor and m.category != category and m.to_room == m.from_room for m in moves)
        counts.append(len(moves) / len(house.rooms))
    # Calibrated: about 2.5 moves per room (fewer where a room has few small objects).
    assert 1.0 < np.mean(counts) <= 3.0


@pytest.mark.skipif(not REARRANGEMENT.exists(), reason=f"rearrangement data absent ({REARRANGEMENT})")
def test_bundled_calibration_matches_the_rearrangement_data():
    stats = rearrangement_statistics(sorted(REARRANGEMENT.glob("rearrangement_*.json.gz")))
    bundled = load_calibration()
    assert json.loads(json.dumps(stats)) == bundled
    assert bundled["moved_per_episode_mean"] == pytest.approx(2.52, abs=0.01)
