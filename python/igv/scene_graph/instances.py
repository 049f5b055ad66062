"""Object instances from labelled point clouds (native PCL pipeline in ``cpp/igv/scene_graph``).

* :func:`cluster_frame` - one frame: per-category VoxelGrid + Euclidean clustering.
* :class:`InstanceMerger` - across frames: same category and overlapping boxes or close
  centroids -> one anchor, with C_conf = mean_score * (1 - exp(-n_obs / n0)) (eq. 2's
  observation confidence; n0 = 2 by default).

Inputs: points (N, 3) float32 world, labels (N,) int32 category ids (negative = no detection,
ignored), scores (N,) float32 in [0, 1]. An empty cloud gives an empty result, not an error.
"""

from __future__ import annotations

import numpy as np

from igv import native_core

_sg = native_core().scene_graph

ClusterParams = _sg.ClusterParams
MergeParams = _sg.MergeParams
InstanceMerger = _sg.InstanceMerger
observation_confidence = _sg.observation_confidence


def cluster_frame(
    points: np.ndarray, labels: np.ndarray, scores: np.ndarray, params: ClusterParams | None = None
) -> dict[str, np.ndarray]:
    """Instances of one frame as a dict of arrays (see ``igv._core.scene_graph.cluster_frame``).

    The C++ call runs without the GIL, so frames can be clustered from worker threads.
    """
    return _sg.cluster_frame(points, labels, scores, params if params is not None else ClusterParams())


def voxel_downsample(
    points: np.ndarray, scores: np.ndarray, voxel_size: float = 0.05
) -> tuple[np.ndarray, ...]:
    """pcl::VoxelGrid centroids (M, 3) and per-voxel mean scores (M,)."""
    return _sg.voxel_downsample(points, scores, voxel_size)
