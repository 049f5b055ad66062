"""The mapping demo (``igv demo --mapping``; ``igv demo`` itself runs a search episode).

A scripted camera sweep through a synthetic two-room house (living room and kitchen joined by a door)
feeds every map layer with the simulator's frames: the OctoMap occupancy projection, the explored mask
M_exp, the VLM score map (eqs. 7-9, v_obs from the oracle VLM scorer fused over the prompt set, eq. 6) and
the Information Gain Map (eqs. 3, 11). The figure ``mapping.png`` shows the four layers side by side.

The IGM prior here is the house's own furniture as anchors (a perfect scene graph) with association
weights from the demo's context knowledge (furniture that usually supports the target weighs more);
the full pipeline builds it from a prior exploration and text embeddings (``igv.scene_graph.igm``).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from igv import native_core
from igv.core.observation import CameraConfig
from igv.knowledge.categories import normalise_category
from igv.knowledge.prompts import ContextKnowledge, PromptSet, build_prompt_set
from igv.mapping.occupancy import OccupancyMap
from igv.scene_graph.graph import Anchor
from igv.scene_graph.igm import IgmParams, anchor_covariance
from igv.sim.camera import Camera, default_palette
from igv.sim.geometry import make_box, wall_panel_boxes
from igv.sim.perception.oracle import OracleScorer
from igv.sim.world import FLOOR, WALL, Instance, Room, World
from igv.viz.mapping_figure import MappingLayers, save_mapping_figure

TARGET = "Mug"
KNOWLEDGE = ContextKnowledge(
    rooms=("kitchen", "dining room"), furniture=("counter top", "table"), objects=("cup",)
)
SUPPORT_WEIGHT = 3.0  # association weight of furniture named in KNOWLEDGE.furniture (others weigh 1)
WALL_HEIGHT, WALL_THICKNESS = 2.5, 0.1
HOUSE_X, HOUSE_Y, DIVIDER_X = 9.0, 5.0, 5.0  # metres; the door in the divider spans y in [2, 3]

# category, box (cx, cy, cz, sx, sy, sz), index of the supporting object (or None)
FURNITURE: list[tuple[str, tuple[float, ...], int | None]] = [
    ("Sofa", (1.0, 4.2, 0.375, 2.0, 0.9, 0.75), None),
    ("Table", (2.0, 2.5, 0.225, 1.0, 0.6, 0.45), None),
    ("Shelf", (4.55, 0.5, 0.9, 0.6, 0.4, 1.8), None),
    ("CounterTop", (8.5, 2.5, 0.45, 0.8, 3.0, 0.9), None),
    ("Fridge", (6.0, 4.5, 0.9, 0.8, 0.7, 1.8), None),
    ("Chair", (7.0, 1.2, 0.45, 0.5, 0.5, 0.9), None),
    ("Mug", (8.4, 3.0, 0.95, 0.1, 0.1, 0.1), 3),
    ("Book", (4.55, 0.5, 1.85, 0.2, 0.15, 0.1), 2),
]
SUPPORTING = {"Sofa", "Table", "Shelf", "CounterTop", "Fridge", "Chair"}


def demo_world() -> World:
    """The two-room box house of the demo (floor, walls with a door, furniture, a mug on the counter)."""
    categories = [FLOOR, WALL, *dict.fromkeys(c for c, _, _ in FURNITURE)]
    floor = make_box(0.5 * HOUSE_X, 0.5 * HOUSE_Y, -0.025, HOUSE_X, HOUSE_Y, 0.05)
    instances = [Instance(0, FLOOR, floor[None])]
    outline = [(0, 0), (HOUSE_X, 0), (HOUSE_X, HOUSE_Y), (0, HOUSE_Y), (0, 0)]
    walls = [(outline[i], outline[i + 1], []) for i in range(4)]
    walls.append(((DIVIDER_X, 0.0), (DIVIDER_X, HOUSE_Y), [(2.0, 3.0, 0.0, 2.1)]))  # the door
    for p0, p1, holes in walls:
        boxes = np.array(wall_panel_boxes(p0, p1, WALL_HEIGHT, WALL_THICKNESS, holes))
        instances.append(Instance(len(instances), WALL, boxes))
    first = len(instances)
    for category, (cx, cy, cz, sx, sy, sz), parent in FURNITURE:
        room = "kitchen" if cx > DIVIDER_X else "living"
        box = make_box(cx, cy, cz, sx, sy, sz)[None]
        support = None if parent is None else first + parent
        instances.append(
            Instance(len(instances), category, box, room, support, f"{category}-{len(instances)}")
        )
    rooms = [
        Room("living", "LivingRoom", np.array([(0, 0), (DIVIDER_X, 0), (DIVIDER_X, HOUSE_Y), (0, HOUSE_Y)])),
        Room(
            "kitchen",
            "Kitchen",
            np.array([(DIVIDER_X, 0), (HOUSE_X, 0), (HOUSE_X, HOUSE_Y), (DIVIDER_X, HOUSE_Y)]),
        ),
    ]
    return World("demo-two-rooms", categories, instances, rooms, source="igv.runs.demo")


def sweep_path() -> np.ndarray:
    """(N, 3) robot (x, y, yaw): a full turn in the living room, through the door, a turn in the kitchen."""
    turn = np.linspace(0.0, 2.0 * math.pi, 13)[:-1]
    path = [(1.5, 1.5, yaw) for yaw in turn]
    path += [
        (x, y, math.atan2(2.5 - 1.5, 4.0 - 1.5))
        for x, y in zip(np.linspace(1.5, 4.0, 6)[1:], np.linspace(1.5, 2.5, 6)[1:], strict=True)
    ]
    path += [(x, 2.5, 0.0) for x in np.linspace(4.0, 6.5, 6)[1:]]
    path += [(6.5, 2.5, yaw) for yaw in turn]
    return np.asarray(path, dtype=np.float64)


def demo_anchors(world: World, knowledge: ContextKnowledge) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """IGM components (eqs. 4-5) for the furniture, as a perfect scene graph would give them: mu and
    Sigma by ``igv.scene_graph.igm``'s rules, phi proportional to the demo association weight."""
    supports = set(knowledge.furniture)
    params = IgmParams()
    mu, sigma, weight = [], [], []
    for inst in world.instances:
        if inst.category not in SUPPORTING:
            continue
        cx, cy, cz, sx, sy, sz, _ = inst.box  # axis-aligned in the demo house
        half = 0.5 * np.array([sx, sy, sz])
        centre = np.array([cx, cy, cz])
        anchor = Anchor(inst.id, inst.category, 1.0, centre, centre - half, centre + half)
        mu.append(anchor.position_2d)
        sigma.append(anchor_covariance(anchor, params))
        weight.append(SUPPORT_WEIGHT if normalise_category(inst.category) in supports else 1.0)
    phi = np.asarray(weight) / np.sum(weight)  # eq. 4
    return np.asarray(mu), np.asarray(sigma), phi


def run_sweep(camera_config: CameraConfig | None = None) -> MappingLayers:
    """Renders the scripted sweep and feeds every frame to the four layers."""
    mapping = native_core().mapping
    world = demo_world()
    camera = Camera(world.box_world, camera_config or CameraConfig())
    cfg = camera.config
    grid = world.grid
    occupancy = OccupancyMap(grid)
    explored = mapping.ExploredMask(grid)
    vlm = mapping.VlmScoreMap(grid)
    igm = mapping.InfoGainMap(grid)
    igm.set_anchors(*demo_anchors(world, KNOWLEDGE))
    prompts: PromptSet = build_prompt_set(TARGET, KNOWLEDGE, source="demo")
    scorer = OracleScorer(world, TARGET)
    palette = default_palette(len(world.categories))

    path = sweep_path()
    v_obs = np.empty(len(path))
    for step, (x, y, yaw) in enumerate(path):
        obs = camera.observe(x, y, yaw, step, palette)
        pose = obs.camera
        occupancy.insert_observation(obs, cfg)
        explored.update(obs.depth, pose, cfg.hfov)
        v_obs[step] = prompts.fuse(scorer.scores(obs, list(prompts.prompts)))  # eq. 6
        vlm.update(pose, obs.depth, v_obs[step], cfg.hfov, cfg.max_depth)  # eqs. 7-9
    igm.refresh(explored, vlm)
    mode = igm.best_unexplored_mode()
    return MappingLayers(
        grid=grid,
        occupancy=occupancy.project(),
        frontiers=occupancy.frontiers(),
        explored=np.array(explored.mask()),
        vlm_confidence=np.array(vlm.confidence()),
        vlm_value=np.array(vlm.value()),
        igm_mass=np.array(igm.mass()),
        igm_entropy=np.array(igm.entropy()),
        best_mode=None if mode is None else (float(mode[0]), float(mode[1])),
        trajectory=path,
        v_obs=v_obs,
        last_rgb=obs.rgb,
    )


def run_demo(out: Path) -> Path:
    """Runs the sweep and writes ``out/mapping.png`` (the four layers side by side); returns its path."""
    layers = run_sweep()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return save_mapping_figure(
        layers, out / "mapping.png", title=f"Mapping demo: searching for a {TARGET.lower()}"
    )
