"""Category-name normalisation and the default vocabulary."""

import json
import os
from pathlib import Path

import pytest

from igv.knowledge.categories import (
    PROCTHOR_FURNITURE_TYPES,
    PROCTHOR_OBJECT_TYPES,
    PROCTHOR_STRUCTURAL_TYPES,
    Vocabulary,
    normalise_category,
)

REPO = Path(__file__).resolve().parents[2]
SHARED_DATA = Path(os.environ.get("IGV_SHARED_DATA", REPO.parent / "shared" / "data"))


@pytest.mark.parametrize(
    ("raw", "natural"),
    [
        ("HousePlant", "house plant"),
        ("TVStand", "tv stand"),
        ("AlarmClock", "alarm clock"),
        ("PaperTowelRoll", "paper towel roll"),
        ("LivingRoom", "living room"),
        ("ArmChair", "armchair"),
        ("CD", "cd"),
        ("Desktop", "desktop computer"),
        ("dining-table", "dining table"),
        ("potted_plant", "potted plant"),
        ("Shelf2", "shelf 2"),
        ("Room12B", "room 12 b"),
        ("  flower   pot ", "flower pot"),
        ("vase", "vase"),
        ("Bedroom", "bedroom"),
        ("Living_Room", "living room"),
    ],
)
def test_normalise_category(raw, natural):
    assert normalise_category(raw) == natural


def test_normalise_is_idempotent_on_the_vocabulary():
    vocab = Vocabulary.default()
    for word in (*vocab.rooms, *vocab.furniture, *vocab.objects):
        assert normalise_category(word) == word


@pytest.mark.parametrize("bad", ["", "   "])
def test_normalise_rejects_empty(bad):
    with pytest.raises(ValueError, match="non-empty"):
        normalise_category(bad)


def test_normalise_rejects_non_string():
    with pytest.raises(TypeError, match="str"):
        normalise_category(3)


def test_default_vocabulary_is_natural_words_without_overlap():
    vocab = Vocabulary.default()
    assert vocab.rooms == ("bedroom", "kitchen", "living room", "bathroom")
    assert "house plant" in vocab.objects and "tv stand" in vocab.furniture
    assert not set(vocab.furniture) & set(vocab.objects)


def test_vocabulary_from_json_validates(tmp_path):
    good = tmp_path / "v.json"
    good.write_text(json.dumps({"rooms": ["Garage"], "furniture": ["WorkBench"], "objects": ["Drill"]}))
    vocab = Vocabulary.from_json(good)
    assert vocab.rooms == ("garage",) and vocab.furniture == ("work bench",)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"rooms": ["garage"], "furniture": "bench", "objects": ["drill"]}))
    with pytest.raises(ValueError, match="furniture"):
        Vocabulary.from_json(bad)
    empty = tmp_path / "empty.json"
    empty.write_text(json.dumps({"rooms": [], "furniture": ["bench"], "objects": ["drill"]}))
    with pytest.raises(ValueError, match="rooms"):
        Vocabulary.from_json(empty)
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        Vocabulary.from_json(broken)


def test_vocabulary_split_covers_the_asset_database_exactly():
    path = SHARED_DATA / "procthor" / "asset-database.json"
    if not path.exists():
        pytest.skip(f"shared data not found at {path} (set IGV_SHARED_DATA)")
    names = set(json.loads(path.read_text()))
    split = [set(PROCTHOR_FURNITURE_TYPES), set(PROCTHOR_OBJECT_TYPES), set(PROCTHOR_STRUCTURAL_TYPES)]
    assert set().union(*split) == names
    assert sum(len(s) for s in split) == len(names)  # a partition: no name in two groups
