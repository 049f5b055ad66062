"""Independent numpy/scipy reference for the C++ clustering (used by tests and the benchmark).

It re-implements the same pipeline without PCL: voxel centroids as in ``pcl::VoxelGrid``
(voxel index ``floor(p * (1 / leaf))`` computed in float32, the centroid and mean score of the
points in each voxel), then connected components of the graph "voxel centroids closer than the
tolerance" (``scipy.spatial.cKDTree.query_pairs`` + ``scipy.sparse.csgraph``), which is exactly what
Euclidean cluster extraction computes. It is slower, but shares no code with the native path.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


def voxelise(points: np.ndarray, scores: np.ndarray, leaf: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel centroids (M, 3) and mean scores (M,) of a cloud, PCL VoxelGrid semantics."""
    pts = np.asarray(points, dtype=np.float32)
    if len(pts) == 0:
        return np.zeros((0, 3), np.float32), np.zeros(0, np.float32)
    inv = np.float32(1.0) / np.float32(leaf)
    ijk = np.floor(pts * inv).astype(np.int64)
    _, inverse, counts = np.unique(ijk, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((len(counts), 3), np.float64)
    np.add.at(sums, inverse, pts.astype(np.float64))
    score_sums = np.bincount(inverse, weights=np.asarray(scores, np.float64), minlength=len(counts))
    return (sums / counts[:, None]).astype(np.float32), (score_sums / counts).astype(np.float32)


def euclidean_components(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Component label per point of the graph joining points closer than ``tolerance``."""
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64)
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return labels


def reference_clusters(
    points: np.ndarray,
    labels: np.ndarray,
    scores: np.ndarray,
    voxel_size: float = 0.05,
    tolerance: float = 0.10,
    min_size: int = 3,
    max_size: int = 1_000_000,
) -> list[dict]:
    """Clusters per category as dicts (category, centroid, box_min, box_max, num_points, mean_score)."""
    out: list[dict] = []
    for category in np.unique(labels[labels >= 0]):
        mask = labels == category
        vox, vox_scores = voxelise(points[mask], scores[mask], voxel_size)
        comp = euclidean_components(vox, tolerance)
        for c in np.unique(comp):
            members = vox[comp == c]
            if not (min_size <= len(members) <= max_size):
                continue
            out.append(
                {
                    "category": int(category),
                    "centroid": members.astype(np.float64).mean(axis=0),
                    "box_min": members.min(axis=0),
                    "box_max": members.max(axis=0),
                    "num_points": len(members),
                    "mean_score": float(vox_scores[comp == c].mean()),
                }
            )
    return out
