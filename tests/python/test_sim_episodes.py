"""Episode generation, JSON round trip, validation and the ``igv sim`` commands."""

from __future__ import annotations

import gzip

import numpy as np
import pytest
from typer.testing import CliRunner

from igv.cli import app
from igv.sim.episodes import (
    MIN_GEODESIC,
    TARGET_CATEGORIES,
    EpisodeError,
    apply_relocations,
    generate_episodes,
    load_episodes,
    save_episodes,
    validate_episode,
)
from igv.sim.procthor import load_procthor


@pytest.fixture(scope="module")
def worlds():
    return [load_procthor(index=i) for i in range(2)]


def test_episodes_are_valid_seeded_and_round_trip(worlds, tmp_path):
    episodes = generate_episodes(worlds, 4, relocation=1.0, seed=5)
    assert [e.house for e in episodes] == [worlds[0].name, worlds[1].name] * 2
    again = generate_episodes(worlds, 4, relocation=1.0, seed=5)
    assert [e.to_dict() for e in episodes] == [e.to_dict() for e in again]
    path = save_episodes(episodes, tmp_path / "eps.json")
    loaded = load_episodes(path)
    assert [e.to_dict() for e in loaded] == [e.to_dict() for e in episodes]
    zipped = tmp_path / "eps.json.gz"  # as docs/results keeps them
    zipped.write_bytes(gzip.compress(path.read_bytes()))
    assert [e.to_dict() for e in load_episodes(zipped)] == [e.to_dict() for e in episodes]
    for e in loaded:
        world_T = worlds[0] if e.house == worlds[0].name else worlds[1]
        world_t = apply_relocations(world_T, e.relocations)
        assert e.object_category in TARGET_CATEGORIES
        distance = validate_episode(world_T, world_t, e)
        assert distance == pytest.approx(e.info["geodesic_distance"]) and distance >= MIN_GEODESIC
        assert world_t.is_navigable(e.start_position[:2])
        # Targets at t are where the relocations put them.
        for rel in e.relocations:
            assert np.allclose(world_t.instance(rel["instance_id"]).box, rel["to_box"])


def test_bad_episode_files_are_rejected(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(EpisodeError, match="not valid JSON"):
        load_episodes(bad)
    bad.write_text('{"format": "igv-objectnav-episodes", "version": 1, "episodes": [{"episode_id": "x"}]}')
    with pytest.raises(EpisodeError, match=r"episodes\[0\]: missing field"):
        load_episodes(bad)
    not_zipped = tmp_path / "plain.json.gz"
    not_zipped.write_text("{}")
    with pytest.raises(EpisodeError, match="plain.json.gz: not a gzip file"):
        load_episodes(not_zipped)


def test_cli_episodes_and_render(tmp_path):
    runner = CliRunner()
    out = tmp_path / "eps.json"
    result = runner.invoke(
        app,
        [
            "sim",
            "episodes",
            "--count",
            "2",
            "--relocation",
            "0.5",
            "--seed",
            "3",
            "--index",
            "0",
            "--out",
            str(out),
        ],
    )
    assert result.exit_code == 0, result.output
    assert len(load_episodes(out)) == 2
    png = tmp_path / "map.png"
    result = runner.invoke(app, ["sim", "render", "--index", "0", "--episode", str(out), "--out", str(png)])
    assert result.exit_code == 0, result.output
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    result = runner.invoke(app, ["sim", "render", "--index", "1", "--episode", str(out), "--out", str(png)])
    assert result.exit_code == 2 and "no episode for house 'procthor-dev-57'" in result.output


def test_a_house_that_cannot_host_an_episode_is_skipped_with_a_warning(worlds):
    only_in_second = sorted(
        {i.category for i in worlds[1].instances} - {i.category for i in worlds[0].instances}
    )
    category = next(c for c in only_in_second if _hosts(worlds[1], c))
    with pytest.warns(UserWarning, match=rf"{worlds[0].name}.*none of the target categories"):
        episodes = generate_episodes(worlds, 3, relocation=0.0, seed=1, categories=[category])
    assert [e.house for e in episodes] == [worlds[1].name] * 3
    assert {e.object_category for e in episodes} == {category}
    with pytest.raises(EpisodeError, match="no house can host an episode"), pytest.warns(UserWarning):
        generate_episodes(worlds[:1], 1, relocation=0.0, seed=1, categories=[category])


def _hosts(world, category: str) -> bool:
    try:
        generate_episodes([world], 1, relocation=0.0, seed=1, categories=[category])
    except EpisodeError:
        return False
    return True
