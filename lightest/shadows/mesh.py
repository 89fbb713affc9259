"""The occluder surface as a triangle mesh, made solid down to the plane.

The camera sees only the front of each object. Triangulating the visible surface on the pixel
grid (broken where the depth jumps) and extruding it along -n to the plane turns every object
into a solid whose shadows include those of its unseen back. The extrusion's bottom cap is not
built: it lies on the plane, so it could shadow only its own footprint, and for any light above
the plane a footprint point is inside the solid, already shadowed by the top or a wall.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import open3d as o3d
from scipy import sparse
from scipy.sparse.csgraph import connected_components

if TYPE_CHECKING:
    import numpy.typing as npt

#: R200 depth noise: sigma ~= NOISE_COEFFICIENT * z**2 metres (z in metres).
NOISE_COEFFICIENT = 0.003


class Mesh(NamedTuple):
    """Triangles in the camera frame: ``vertices`` (V, 3) float32 metres, ``faces`` (F, 3)
    int32 vertex indices. ``closed``: the faces are oriented alike and bound a solid but for
    its base on the plane, so every shadow ray crosses a face turned toward the light and the
    renderer may skip the others; otherwise shadows are two-sided."""

    vertices: npt.NDArray[np.float32]
    faces: npt.NDArray[np.int32]
    closed: bool = False


def occluder_mesh(
    points: npt.NDArray[np.floating],
    valid: npt.NDArray[np.bool_],
    occluder_mask: npt.NDArray[np.bool_],
    normal: npt.ArrayLike,
    offset: float,
    *,
    step: int = 2,
    max_slope: float = 6.0,
    noise: float = NOISE_COEFFICIENT,
    sigmas: float = 3.0,
    min_faces: int = 32,
) -> Mesh:
    """Solid occluder mesh from (H, W, 3) camera-frame ``points`` (metres).

    Grid vertices are the pixels every ``step`` rows and columns that are ``valid`` and in
    ``occluder_mask``. Each grid cell gives up to two triangles, whichever diagonal keeps more;
    a triangle is dropped when one of its edges crosses a depth jump: the edge's extent along
    the viewing ray exceeds ``max_slope`` times its extent across the ray (surfaces steeper
    than atan(max_slope) to the image plane read as a jump) plus ``sigmas`` noise sigmas of
    the depth difference (sigma = ``noise`` * z**2 per point). Points below the plane
    ``normal . x + offset = 0`` (normal toward the camera) are lifted onto it, then every
    boundary edge of the surface gets a wall down to the plane along -normal.

    Pieces of fewer than ``min_faces`` connected triangles are dropped: flying pixels and
    depth specks at object edges, which the walls would turn into thin pillars as tall as
    the object beside them, casting long shadows nothing casts (real objects, even partly
    hidden ones, span hundreds of triangles).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[2] != 3:
        msg = f"points must be (H, W, 3), got {points.shape}"
        raise ValueError(msg)
    if valid.shape != points.shape[:2] or occluder_mask.shape != points.shape[:2]:
        msg = f"masks {valid.shape}, {occluder_mask.shape} do not match points {points.shape[:2]}"
        raise ValueError(msg)
    length = float(np.linalg.norm(normal))
    n = np.asarray(normal, dtype=np.float64).reshape(3) / length
    d = float(offset) / length
    grid = points[::step, ::step]
    nodes = (valid & occluder_mask)[::step, ::step] & np.isfinite(grid).all(axis=2)
    tolerance = sigmas * noise * np.sqrt(2.0)
    faces = _grid_faces(grid, nodes, max_slope, tolerance)
    faces = faces[_component_sizes(faces, nodes.size) >= min_faces]
    top = grid.reshape(-1, 3)
    used, faces = np.unique(faces, return_inverse=True)
    faces = faces.reshape(-1, 3)
    top = top[used]
    height = top @ n + d
    top = top - np.minimum(height, 0.0)[:, None] * n
    return _extrude(top, faces, n, d)


def _grid_faces(
    grid: npt.NDArray[np.float64],
    nodes: npt.NDArray[np.bool_],
    max_slope: float,
    tolerance: float,
) -> npt.NDArray[np.int64]:
    """(F, 3) flat grid indices of the triangles of every 2x2 cell, jumps excluded."""
    rows, cols = nodes.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    a, b, c, d = (
        (slice(0, -1), slice(0, -1)),
        (slice(0, -1), slice(1, None)),
        (slice(1, None), slice(0, -1)),
        (slice(1, None), slice(1, None)),
    )

    def edge(p: tuple[slice, slice], q: tuple[slice, slice]) -> npt.NDArray[np.bool_]:
        return nodes[p] & nodes[q] & _smooth(grid[p], grid[q], max_slope, tolerance)

    ab, ac, bd, cd = edge(a, b), edge(a, c), edge(b, d), edge(c, d)
    bc, ad = edge(b, c), edge(a, d)
    # Diagonal b-c splits a cell into (a, b, c) and (b, d, c); a-d into (a, b, d) and (a, d, c).
    split_bc = (ab & bc & ac, bd & cd & bc)
    split_ad = (ab & bd & ad, ad & cd & ac)
    use_ad = (split_ad[0].astype(int) + split_ad[1]) > (split_bc[0].astype(int) + split_bc[1])
    corners = [index[s] for s in (a, b, c, d)]
    ia, ib, ic, id_ = corners
    triangles = [
        (split_bc[0] & ~use_ad, (ia, ib, ic)),
        (split_bc[1] & ~use_ad, (ib, id_, ic)),
        (split_ad[0] & use_ad, (ia, ib, id_)),
        (split_ad[1] & use_ad, (ia, id_, ic)),
    ]
    faces = [np.stack([v[keep] for v in verts], axis=1) for keep, verts in triangles]
    return np.concatenate(faces)


def _component_sizes(faces: npt.NDArray[np.int64], n_vertices: int) -> npt.NDArray[np.intp]:
    """(F,) number of faces in each face's edge-connected piece of the surface."""
    if len(faces) == 0:
        return np.zeros(0, dtype=np.intp)
    edges = faces[:, [0, 1, 1, 2]].reshape(-1, 2)
    graph = sparse.coo_array(
        (np.ones(len(edges), dtype=np.int8), (edges[:, 0], edges[:, 1])),
        shape=(n_vertices, n_vertices),
    )
    _, labels = connected_components(graph, directed=False)
    piece = labels[faces[:, 0]]
    return np.bincount(piece)[piece]


def _smooth(
    p: npt.NDArray[np.float64], q: npt.NDArray[np.float64], max_slope: float, tolerance: float
) -> npt.NDArray[np.bool_]:
    """Whether segments p-q (..., 3) lie on one surface rather than across a depth jump."""
    ray = p + q
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    delta = q - p
    along = np.sum(delta * ray, axis=-1)
    across = np.linalg.norm(delta - along[..., None] * ray, axis=-1)
    z = np.maximum(p[..., 2], q[..., 2])
    return np.abs(along) <= max_slope * across + tolerance * z * z


def _extrude(
    top: npt.NDArray[np.float64], faces: npt.NDArray[np.int64], n: npt.NDArray[np.float64], d: float
) -> Mesh:
    """The surface plus walls from its boundary edges (used by one face) down to the plane.

    Each wall runs along its edge against the face's direction, so the walls continue the
    surface's orientation and the whole is closed but for its base on the plane.
    """
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, first, counts = np.unique(
        np.sort(directed, axis=1), axis=0, return_index=True, return_counts=True
    )
    boundary = directed[first[counts == 1]]
    rim, local = np.unique(boundary, return_inverse=True)
    local = local.reshape(-1, 2) + len(top)
    feet = top[rim] - (top[rim] @ n + d)[:, None] * n
    i, j = boundary[:, 0], boundary[:, 1]
    fi, fj = local[:, 0], local[:, 1]
    walls = np.concatenate([np.stack([j, i, fi], axis=1), np.stack([j, fi, fj], axis=1)])
    vertices = np.concatenate([top, feet]).astype(np.float32)
    return Mesh(vertices, np.concatenate([faces, walls]).astype(np.int32), closed=True)


def simplify_mesh(mesh: Mesh, *, max_faces: int) -> Mesh:
    """``mesh`` decimated to at most ``max_faces`` triangles (quadric error, Open3D).

    Rendering cost grows with faces times lights, and the flat faces of typical objects need
    few triangles: on a CPU rasterizer this trades a little shadow-edge accuracy for speed.
    Collapses keep vertices on the planes of their faces, so the walls' feet stay on the plane,
    and keep the faces' orientation, so a closed mesh stays closed (up to rare flipped faces).
    """
    if len(mesh.faces) <= max_faces:
        return mesh
    legacy = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64)),
        o3d.utility.Vector3iVector(mesh.faces),
    )
    simple = legacy.simplify_quadric_decimation(max_faces, boundary_weight=1000.0)
    return Mesh(
        np.asarray(simple.vertices, np.float32),
        np.asarray(simple.triangles, np.int32),
        closed=mesh.closed,
    )
