"""A hand-made Gibson-format semantic map (16 channels, 5 cm cells) for tests that must not need the data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from igv.sim.gibson import RAW_CATEGORIES

H, W = 64, 100
ORIGIN_CM = (-120.0, 40.0)
# Half-open cell rectangles (r0, c0, r1, c1).
FLOOR = (10, 10, 50, 90)
SOFA = (12, 12, 20, 30)  # on the floor area
VASE = (14, 14, 16, 16)  # over the sofa: rests on it
CHAIR = (40, 70, 46, 76)  # on the floor area
PLANT = (40, 20, 44, 24)  # floor-standing
CUP = (56, 44, 58, 46)  # in unlabelled cells below the floor: on unlabelled furniture
BOOK = (2, 60, 4, 64)  # in unlabelled cells above the floor: on other unlabelled furniture


def channel(name: str) -> int:
    return 1 + RAW_CATEGORIES.index(name)


def semantic_map() -> np.ndarray:
    sem = np.zeros((16, H, W), dtype=np.uint8)
    r0, c0, r1, c1 = FLOOR
    sem[0, r0:r1, c0:c1] = 1
    for name, (r0, c0, r1, c1) in (
        ("couch", SOFA),
        ("vase", VASE),
        ("chair", CHAIR),
        ("potted plant", PLANT),
        ("cup", CUP),
        ("book", BOOK),
    ):
        sem[channel(name), r0:r1, c0:c1] = 1
        sem[0, r0:r1, c0:c1] = 0  # the data's navigable channel never covers an object
    return sem


def write_map(path: Path, scene: str = "Testhouse", floor: int = 0) -> Path:
    np.savez(
        path,
        **{
            f"{scene}__floor{floor}__sem_map": semantic_map(),
            f"{scene}__floor{floor}__origin_cm": np.array(ORIGIN_CM),
            f"{scene}__floor{floor}__floor_height_cm": np.array(0.0),
        },
    )
    return path
