"""Build the ProcTHOR sample shipped as package data (``igv/data/procthor/``), reproducibly.

``igv sim make-sample --houses houses_dev.jsonl.gz --out python/igv/data/procthor`` picks the houses with
the most rooms and the most target categories among their small objects, stamps each with an ``id``
(``procthor-dev-<line index>``) and writes only the assets those houses use (assetId, objectType,
boundingBox, secondaryProperties; every objectType key is kept so category ids match the full database),
plus the generator's receptacle and room-placement statistics used by the change model. See
``third_party_notes/procthor.md`` for attribution.
"""

from __future__ import annotations

import gzip
import json
from pathlib import Path
from typing import Any

from igv.sim.procthor import iter_house_lines

ASSET_FIELDS = ("assetId", "objectType", "boundingBox", "secondaryProperties")
ROOM_PLACEMENT_KEYS = ("inKitchens", "inLivingRooms", "inBedrooms", "inBathrooms")


def _asset_ids(obj: dict[str, Any]) -> set[str]:
    ids = {obj["assetId"]}
    for child in obj.get("children", []) or []:
        ids |= _asset_ids(child)
    return ids


def _house_score(house: dict[str, Any], types: dict[str, str], targets: set[str]) -> tuple[int, int, int]:
    child_types = {types[c["assetId"]] for o in house["objects"] for c in o.get("children", []) or []}
    return len(house["rooms"]), len(child_types & targets), len(house["objects"])


def write_sample(houses: Path, out_dir: Path, count: int = 10, assets: Path | None = None) -> list[str]:
    """Write houses.jsonl.gz, asset-database.json.gz, receptacles.json.gz, placement.json.gz; return ids."""
    from igv.sim.episodes import TARGET_CATEGORIES

    source = houses.parent
    database = json.loads((assets or source / "asset-database.json").read_text())
    types = {a["assetId"]: t for t, entries in database.items() for a in entries}
    lines = [(i, h) for i, (_, h) in enumerate(iter_house_lines(houses))]
    ranked = sorted(
        lines, key=lambda ih: (_house_score(ih[1], types, set(TARGET_CATEGORIES)), -ih[0]), reverse=True
    )[:count]
    ranked.sort(key=lambda ih: ih[0])
    stem = houses.name.split(".")[0].replace("houses_", "")
    used: set[str] = set()
    out_dir.mkdir(parents=True, exist_ok=True)
    ids = []
    text = []
    for index, house in ranked:
        house = {"id": f"procthor-{stem}-{index}", **house}
        ids.append(house["id"])
        for obj in house["objects"]:
            used |= _asset_ids(obj)
        text.append(json.dumps(house, separators=(",", ":")) + "\n")
    with gzip.GzipFile(out_dir / "houses.jsonl.gz", "wb", mtime=0) as f:
        f.write("".join(text).encode("utf-8"))
    subset = {
        t: [{k: a[k] for k in ASSET_FIELDS if k in a} for a in entries if a["assetId"] in used]
        for t, entries in database.items()
    }
    _write_gz_json(out_dir / "asset-database.json.gz", subset)
    _write_gz_json(out_dir / "receptacles.json.gz", json.loads((source / "receptacles.json").read_text()))
    placement = json.loads((source / "placement-annotations.json").read_text())
    _write_gz_json(out_dir / "placement.json.gz", {k: placement[k] for k in ROOM_PLACEMENT_KEYS})
    return ids


def _write_gz_json(path: Path, data: Any) -> None:
    # mtime=0 keeps the bytes identical between runs.
    with gzip.GzipFile(path, "wb", mtime=0) as f:
        f.write(json.dumps(data, separators=(",", ":"), sort_keys=True).encode("utf-8"))
