"""The occluder surface as a triangle mesh, made solid down to the plane.

The camera sees only the front of each object. Triangulating the visible surface on the pixel
grid (broken where the depth jumps) and extruding it along -n to the plane turns every object
into a solid whose shadows include those of its unseen back. The extrusion's bottom cap is not
built: it lies on the plane, so it could shadow only its own footprint, and for any light above
the plane a footprint point is inside the solid, already shadowed by the top or a wall.

Where an object overhangs the table (a sphere's lower half), the vertical drop below its rim
fills space the camera sees through to the table: a skirt that casts shadows nothing casts,
and the light fits trade position against them. With the camera given, such a wall runs
instead along the camera ray through its rim vertex, which bounds what the camera cannot see,
as far as the object's footprint.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import open3d as o3d
from scipy import ndimage, sparse
from scipy.sparse.csgraph import connected_components

from lightest.camera import project
from lightest.geometry import NOISE_COEFFICIENT, plane_axes

if TYPE_CHECKING:
    from collections.abc import Callable

    import numpy.typing as npt

    from lightest.interfaces import Intrinsics

    #: Whether the camera sees past each of (K, 3) points.
    SeenThrough = Callable[[npt.NDArray[np.float64]], npt.NDArray[np.bool_]]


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
    camera: Intrinsics | None = None,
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

    ``camera``: the intrinsics the points were seen with. With it, a rim vertex whose vertical
    drop the camera sees past at half its height (the depth there lies ``sigmas`` noise sigmas
    beyond) drops instead along its camera ray, until that leaves the footprint of the
    surface on the plane.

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
    seen = None
    if camera is not None:
        depth = np.where(valid & np.isfinite(points[..., 2]), points[..., 2], np.nan)

        def seen(queries: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
            return _seen_through(queries, depth, camera, noise * sigmas)

    return _extrude(top, faces, n, d, seen)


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


def _seen_through(
    queries: npt.NDArray[np.float64],
    depth: npt.NDArray[np.float64],
    camera: Intrinsics,
    margin: float,
) -> npt.NDArray[np.bool_]:
    """Whether the (H, W) ``depth`` observed along each of (K, 3) points' rays lies beyond the
    point by more than ``margin`` * z² (its noise): the camera sees that space empty."""
    z = queries[:, 2]
    ahead = z > 0
    u, v = project(np.where(ahead[:, None], queries, 1.0), camera)
    u, v = np.rint(u), np.rint(v)
    inside = ahead & (u >= 0) & (u < depth.shape[1]) & (v >= 0) & (v < depth.shape[0])
    observed = np.full(len(z), np.nan)
    observed[inside] = depth[v[inside].astype(np.intp), u[inside].astype(np.intp)]
    with np.errstate(invalid="ignore"):
        return observed - z > margin * observed**2


def _footprint(
    top: npt.NDArray[np.float64], faces: npt.NDArray[np.int64], n: npt.NDArray[np.float64]
) -> Callable[[npt.NDArray[np.float64]], npt.NDArray[np.bool_]]:
    """Whether (K, 3) points lie over the surface's shadow straight down onto the plane: its
    vertices' cells on a grid of the median edge length, gaps of up to four cells closed."""
    axes = np.column_stack(plane_axes(n))
    cell = float(np.median(np.linalg.norm(top[faces[:, 0]] - top[faces[:, 1]], axis=1)))
    coordinates = top @ axes
    corner = coordinates.min(axis=0) - 4 * cell
    index = ((coordinates - corner) / cell).astype(np.intp)
    grid = np.zeros(tuple(index.max(axis=0) + 5), dtype=bool)
    grid[index[:, 0], index[:, 1]] = True
    grid |= ndimage.binary_closing(grid, iterations=2)

    def inside(points: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        at = np.floor((points @ axes - corner) / cell).astype(np.intp)
        ok = np.all((at >= 0) & (at < grid.shape), axis=1)
        out = np.zeros(len(points), dtype=bool)
        out[ok] = grid[at[ok, 0], at[ok, 1]]
        return out

    return inside


def _drawn_in(
    top: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    rim: npt.NDArray[np.intp],
    feet: npt.NDArray[np.float64],
    n: npt.NDArray[np.float64],
    d: float,
    seen_through: SeenThrough,
    samples: int = 64,
) -> npt.NDArray[np.float64]:
    """``feet`` of the ``rim`` vertices, those whose vertical drop the camera sees through
    moved along the camera ray's foot on the plane, as far as it stays over the footprint."""
    corners = top[rim]
    along = corners @ n
    through = np.flatnonzero(seen_through(corners - 0.5 * (along + d)[:, None] * n))
    if len(through) == 0:
        return feet
    # The camera sits at the origin: its ray through a vertex meets the plane at t * vertex.
    ray = corners[through] * (-d / along[through])[:, None]
    start = feet[through]
    fractions = np.linspace(0.0, 1.0, samples + 1)
    path = start[:, None] + fractions[None, :, None] * (ray - start)[:, None]
    over = _footprint(top, faces, n)(path.reshape(-1, 3)).reshape(len(through), -1)
    leaves = np.where(over.all(axis=1), samples + 1, np.argmax(~over, axis=1))
    reach = fractions[np.maximum(leaves - 1, 0)]
    out = feet.copy()
    out[through] = start + reach[:, None] * (ray - start)
    return out


def _extrude(
    top: npt.NDArray[np.float64],
    faces: npt.NDArray[np.int64],
    n: npt.NDArray[np.float64],
    d: float,
    seen_through: SeenThrough | None = None,
) -> Mesh:
    """The surface plus walls from its boundary edges (used by one face) down to the plane,
    drawn in where the camera sees through them (:func:`_drawn_in`) if ``seen_through``.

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
    if seen_through is not None and len(rim):
        feet = _drawn_in(top, faces, rim, feet, n, d, seen_through)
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
