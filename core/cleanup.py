"""Scans to clean key-pose meshes: one watertight 2-manifold at the face count the later steps want.

pymeshlab does the work; this module picks the filters, their order and the fall-back when a
scan cannot be repaired in place (re-surfacing it by screened Poisson).
"""

from dataclasses import asdict, dataclass

import numpy as np

from .dependencies import require
from .errors import EStopError
from .meshcheck import as_faces, as_vertices
from .metrics import enclosed_volume


@dataclass(frozen=True)
class MeshReport:
    """What the panel shows before and after cleaning."""

    vertices: int
    faces: int
    boundary_edges: int
    non_manifold_edges: int
    non_manifold_vertices: int
    components: int
    genus: int
    watertight: bool

    def as_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class CleanReport:
    before: MeshReport
    after: MeshReport
    resurfaced: bool  # repair in place failed, the surface was rebuilt from the points


def _meshset(V, F):
    pymeshlab = require("pymeshlab", "Cleaning")

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=V, face_matrix=F.astype(np.int32)))
    return ms


def _report(ms):
    m = ms.get_topological_measures()
    manifold = m["is_mesh_two_manifold"] and m["non_two_manifold_vertices"] == 0
    return MeshReport(
        vertices=m["vertices_number"], faces=m["faces_number"], boundary_edges=m["boundary_edges"],
        non_manifold_edges=m["non_two_manifold_edges"], non_manifold_vertices=m["non_two_manifold_vertices"],
        components=m["connected_components_number"], genus=m["genus"] if manifold else -1,
        watertight=bool(manifold and m["boundary_edges"] == 0 and m["faces_number"] >= 4),
    )


def mesh_report(vertices, faces):
    V = as_vertices(vertices)
    return _report(_meshset(V, as_faces(faces, len(V))))


def _arrays(ms):
    m = ms.current_mesh()
    return m.vertex_matrix().astype(np.float64), m.face_matrix().astype(np.int64)


def _repair(ms):
    ms.meshing_remove_duplicate_vertices()
    ms.meshing_remove_duplicate_faces()
    ms.meshing_remove_null_faces()
    ms.meshing_remove_unreferenced_vertices()
    for _ in range(3):  # removing a fin can leave another non-manifold edge behind
        ms.meshing_repair_non_manifold_edges(method=1)  # split: fins become loose pieces, dropped below
        ms.meshing_repair_non_manifold_vertices()
        if _report(ms).non_manifold_edges == 0:
            break
    ms.meshing_remove_unreferenced_vertices()


def _drop_small_components(ms):
    faces = ms.current_mesh().face_number()
    ms.meshing_remove_connected_component_by_face_number(mincomponentsize=max(10, faces // 50))
    ms.meshing_remove_unreferenced_vertices()


def _close_holes(ms):
    import pymeshlab

    boundary = _report(ms).boundary_edges
    if boundary:
        try:
            ms.meshing_close_holes(maxholesize=boundary + 1, selfintersection=False, refinehole=True)
        except pymeshlab.PyMeshLabException:
            pass  # left open: the watertight check below decides what happens next


def _resurface(ms):
    """A closed surface through the scan's points (for scans too broken to repair in place)."""
    ms.compute_normal_per_vertex()
    ms.generate_surface_reconstruction_screened_poisson(depth=8, preclean=True)
    ms.meshing_remove_connected_component_by_face_number(mincomponentsize=ms.current_mesh().face_number() // 10)
    _repair(ms)


def _resize(ms, target_faces):
    """Even triangles near the target count (isotropic remeshing), then exactly it (quadric collapse)."""
    import pymeshlab

    def collapse_to(faces):
        if ms.current_mesh().face_number() > faces:
            ms.meshing_decimation_quadric_edge_collapse(targetfacenum=faces, preservetopology=True,
                                                        preservenormal=True, qualitythr=0.5, optimalplacement=True)

    area = ms.get_geometric_measures()["surface_area"]
    edge = 0.9 * np.sqrt(4.0 * area / (np.sqrt(3.0) * target_faces))  # a little short: collapse trims the rest
    # Remeshing a dense scan spends most of its time collapsing edges; quadric collapse does that part
    # in a fraction of the time, keeping what 4x the target can show (a third less time in all, the
    # same distance to the scan)
    collapse_to(4 * target_faces)
    ms.meshing_isotropic_explicit_remeshing(targetlen=pymeshlab.PureValue(edge), iterations=6)
    collapse_to(target_faces)


# Where a face's points are measured against the scan (barycentric): its centre, towards each
# corner and towards each edge's middle.
_FACE_POINTS = np.array([[1 / 3, 1 / 3, 1 / 3],
                         [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3],
                         [1 / 6, 5 / 12, 5 / 12], [5 / 12, 1 / 6, 5 / 12], [5 / 12, 5 / 12, 1 / 6]])


def _onto_scan(V, F, scan_V, scan_F, rounds=2):
    """The remeshed surface ``V, F`` moved along its normals so that its faces, not only its
    corners, lie on the scan on average. Remeshing puts the corners on the scan, and every face
    between them then cuts inside where the scan is convex: 1000 faces of the tentacle figure
    were 2.8 % short in volume, 5000 of the Middlebury temple's scan 0.05 % of its size inside it,
    which lost 0.01 of its silhouettes' IoU. Each vertex's offset is the least-squares fit of the
    scan's distance at its faces' points, kept smooth between neighbours and within half an edge."""
    import igl
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    n, k = len(V), len(_FACE_POINTS)
    edges = igl.edges(F)
    reach = 0.5 * np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1).mean()
    adjacency = igl.adjacency_matrix(F).astype(np.float64)
    smooth = sp.diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency
    outward = np.sign(enclosed_volume(V, F))
    tree = igl.AABB()
    tree.init(scan_V, scan_F)
    scan_normals = np.nan_to_num(igl.per_face_normals(scan_V, scan_F, np.array([0.0, 0.0, 1.0])))
    scan_outward = np.sign(enclosed_volume(scan_V, scan_F))
    for _ in range(rounds):
        normals = np.nan_to_num(igl.per_vertex_normals(V, F))
        face_normals = np.nan_to_num(igl.per_face_normals(V, F, np.array([0.0, 0.0, 1.0])))
        points = np.einsum("pc,fcx->fpx", _FACE_POINTS, V[F]).reshape(-1, 3)
        # the distance to the scan, positive outside it (on the side its nearest face faces)
        d2, face, closest = tree.squared_distance(scan_V, scan_F, points)
        side = np.einsum("ij,ij->i", points - closest, scan_normals[face])
        off = np.sqrt(d2) * np.sign(side) * scan_outward * outward  # (along this mesh's own normals)
        weight = np.repeat(igl.doublearea(V, F) / k, k)
        # a point moves by its corners' offsets, blended, each along its own normal
        facing = np.einsum("fcx,fx->fc", normals[F], face_normals)
        rows = np.repeat(np.arange(len(points)), 3)
        A = sp.csr_matrix(((np.tile(_FACE_POINTS, (len(F), 1)) * np.repeat(facing, k, axis=0)).ravel(),
                           (rows, np.repeat(F, k, axis=0).ravel())), shape=(len(points), n))
        H = A.T @ sp.diags(weight) @ A
        scale = H.diagonal().mean()
        t = spsolve((H + 0.05 * scale * smooth + 1e-6 * scale * sp.identity(n)).tocsc(), A.T @ (weight * -off))
        V = V + np.clip(t, -reach, reach)[:, None] * normals
    return V


MAX_TARGET_FACES = 2_000_000  # beyond this remeshing runs for minutes and gigabytes
UPSAMPLING = 8  # a target at most this many times the scan's faces: finer adds triangles, not detail


def max_target_faces(faces):
    """The largest target face count a scan of ``faces`` triangles supports."""
    return int(min(MAX_TARGET_FACES, max(50_000, UPSAMPLING * faces)))


def clean_mesh(vertices, faces, target_faces=5000, progress=None):
    """A scan as one watertight 2-manifold of about ``target_faces`` triangles.

    Removes duplicate and unreferenced vertices, repairs non-manifold edges and vertices,
    drops small components, closes holes and remeshes to the target, its faces fitted onto the
    scan (not only its corners: the scan keeps its size and silhouettes). Returns
    ``(vertices, faces, CleanReport)``; raises EStopError when no closed surface can be made.
    ``progress(fraction, message)`` returning False cancels (EStopError).
    """
    V = as_vertices(vertices, "scan")
    F = as_faces(faces, len(V), "scan")
    if target_faces < 100:
        raise EStopError(f"A target of {target_faces} faces is too few for a character: use at least 100.")
    if target_faces > max_target_faces(len(F)):
        raise EStopError(f"A target of {target_faces:,} faces is more than this scan of {len(F):,} faces supports "
                         f"(at most {max_target_faces(len(F)):,}): lower Target Faces.")
    pymeshlab = require("pymeshlab", "Cleaning")

    def step(fraction, message):
        if progress is not None and progress(fraction, message) is False:
            raise EStopError("Cleaning cancelled: the mesh is unchanged.")

    try:
        return _clean(V, F, target_faces, step)
    except pymeshlab.PyMeshLabException as error:
        raise EStopError(f"MeshLab could not clean this scan ({' '.join(str(error).split())}): "
                         "check it in Edit Mode (Mesh > Clean Up) or rescan.") from None


def _clean(V, F, target_faces, step):
    step(0.0, "Cleaning: repairing")
    ms = _meshset(V, F)
    before = _report(ms)
    _repair(ms)
    if ms.current_mesh().face_number() < 4:
        raise EStopError(f"The scan has only {ms.current_mesh().face_number()} usable faces: "
                         "import the full scan, not a fragment.")
    pieces, usable = _report(ms).components, ms.current_mesh().face_number()
    _drop_small_components(ms)
    if ms.current_mesh().face_number() == 0:
        if pieces > 1:
            raise EStopError(f"The scan falls apart into {pieces:,} pieces of a few faces each (a triangle soup): "
                             "export it with shared vertices, or weld them (Merge by Distance), then clean again.")
        raise EStopError(f"The scan has only {usable} usable faces: import the full scan, not a fragment.")
    step(0.2, "Cleaning: closing holes")
    _close_holes(ms)
    resurfaced = not _report(ms).watertight or _report(ms).components != 1
    if resurfaced:
        step(0.3, "Cleaning: rebuilding the surface from its points")
        _resurface(ms)
    step(0.5, f"Cleaning: remeshing to {target_faces:,} faces")
    scan = _arrays(ms)
    _resize(ms, target_faces)
    for attempt in range(3):  # remeshing can pinch off slivers (split off and dropped) and leave small holes
        step(0.8 + 0.05 * attempt, "Cleaning: final repair")
        _repair(ms)
        _drop_small_components(ms)
        _close_holes(ms)
        if _report(ms).watertight:
            break
    after = _report(ms)
    if not after.watertight:
        raise EStopError(
            f"Could not make the scan watertight ({after.boundary_edges} boundary edges, "
            f"{after.non_manifold_edges} non-manifold edges are left): fill its large holes in Edit Mode "
            "or rescan, then clean again.")
    V, F = _arrays(ms)
    return _onto_scan(V, F, *scan), F, CleanReport(before, after, resurfaced)


def transfer_colours(vertices, old_vertices, old_faces, old_colours):
    """Colours for new vertices from the old surface's colours at their closest points."""
    import igl

    V, Vo = np.asarray(vertices, dtype=np.float64), np.asarray(old_vertices, dtype=np.float64)
    Fo = np.asarray(old_faces, dtype=np.int64)
    _, face, closest = igl.point_mesh_squared_distance(V, Vo, Fo)
    corners = Fo[face]
    bary = igl.barycentric_coordinates(closest, Vo[corners[:, 0]], Vo[corners[:, 1]], Vo[corners[:, 2]])
    return np.clip(np.einsum("ij,ijk->ik", bary, np.asarray(old_colours)[corners]), 0.0, 1.0)
