"""Collision queries between a part's surface and axis-aligned boxes (python-fcl).

The part is held as an FCL bounding-volume hierarchy (OBB-RSS tree) in a fixed frame;
queries are boxes given in another frame that differs from the part's by a translation
only, which is how a finger module (or its sweep along one axis) meets a placed part. This
is the only module that imports fcl.
"""

from __future__ import annotations

import fcl
import numpy as np

from fingerplan.model import SolverError

from .kinematics import boxes_overlap

__all__ = ["MeshCollider", "meshes_collide"]


class MeshCollider:
    """A triangle mesh prepared for box queries.

    Parameters
    ----------
    vertices : (v, 3) float
        Vertex positions, mm.
    faces : (f, 3) int
        Triangles as vertex indices.

    Notes
    -----
    FCL tests boxes against triangles: a box that lies wholly inside the part without
    crossing its surface is not reported. Every box queried here is the sweep of a module
    from outside the part, so it crosses the surface whenever it enters the part.
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        faces = np.ascontiguousarray(faces, dtype=np.int32)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3:
            raise SolverError("collision mesh must be (v, 3) vertices and (f, 3) faces")
        model = fcl.BVHModel()
        model.beginModel(len(vertices), len(faces))
        model.addSubModel(vertices, faces)
        model.endModel()
        self._object = fcl.CollisionObject(model, fcl.Transform())
        self._request = fcl.CollisionRequest()
        self.aabb = np.stack([vertices.min(axis=0), vertices.max(axis=0)], axis=1).ravel()
        self.queries = 0

    def collide_boxes(self, boxes: np.ndarray, shift=(0.0, 0.0, 0.0)) -> np.ndarray:
        """Test which boxes meet the mesh.

        Parameters
        ----------
        boxes : (n, 6) float
            ``(xmin, xmax, ymin, ymax, zmin, zmax)`` in a frame where the mesh is translated
            by ``shift``; NaN boxes are skipped.
        shift : (3,) float
            Position of the mesh frame's origin in the boxes' frame, mm.

        Returns
        -------
        (n,) bool
        """
        boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
        local = boxes - np.repeat(np.asarray(shift, dtype=float), 2)
        hit = np.zeros(len(local), dtype=bool)
        candidate = boxes_overlap(local, self.aabb, tol=0.0)
        for i in np.flatnonzero(candidate):
            lo, hi = local[i, ::2], local[i, 1::2]
            size = hi - lo
            if np.any(size <= 0):
                continue
            box = fcl.CollisionObject(fcl.Box(*size), fcl.Transform((lo + hi) / 2))
            self.queries += 1
            hit[i] = fcl.collide(box, self._object, self._request, fcl.CollisionResult()) > 0
        return hit


def meshes_collide(vertices_a, faces_a, vertices_b, faces_b, shifts) -> np.ndarray:
    """Test whether mesh b, translated by each shift, meets mesh a (FCL, triangle vs triangle).

    Parameters
    ----------
    vertices_a, vertices_b : (v, 3) float
        mm, in one frame.
    faces_a, faces_b : (f, 3) int
    shifts : (n, 3) float
        Translations of mesh b, mm.

    Returns
    -------
    (n,) bool
        Surfaces meet (a mesh wholly inside the other is not reported).
    """

    def model(vertices, faces):
        bvh = fcl.BVHModel()
        bvh.beginModel(len(vertices), len(faces))
        bvh.addSubModel(
            np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int32),
        )
        bvh.endModel()
        return bvh

    first = fcl.CollisionObject(model(vertices_a, faces_a), fcl.Transform())
    second = model(vertices_b, faces_b)
    request = fcl.CollisionRequest()
    hits = []
    for shift in np.asarray(shifts, dtype=float).reshape(-1, 3):
        moved = fcl.CollisionObject(second, fcl.Transform(shift))
        hits.append(fcl.collide(first, moved, request, fcl.CollisionResult()) > 0)
    return np.array(hits, dtype=bool)
