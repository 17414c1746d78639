"""Clearance of a whole arm: the distance from each link's URDF collision geometry to spherical obstacles.

The collision geometry is the URDF's ``<collision>`` elements, read by pinocchio and measured by
coal (issue 23, item 3). For the iCub every arm link carries one binary STL mesh; a URDF may also
give primitives (box, cylinder, sphere), which are handled too.

What coal returns, measured on the iCub meshes with coal 3.0.3, and what this module does about it:

* A mesh (``coal.BVHModelOBBRSS``) is a soup of triangles, not a solid: the distance of a point
  to it is the unsigned distance to the nearest triangle (exact: within 1e-16 m of a brute-force
  point-triangle distance), positive also when the point lies inside the link. The sign is decided
  here by the generalised winding number of the mesh around the point (Jacobson et al. 2013,
  "Robust inside-outside segmentation using generalized winding numbers"): |w| > 1/2 inside. It
  costs ~0.1 us per triangle (2.4 ms for the upper arm's 17968), so it is only evaluated for a
  point inside the mesh's convex hull (coal's GJK/EPA distance to the hull <= 0, ~7 us), itself
  only asked for a point inside the mesh's bounding box; any other point is outside the mesh.
  The sign of the nearest feature's angle-weighted pseudonormal (Baerentzen and Aanaes 2005) would
  be O(1), but these CAD meshes are not clean 2-manifolds (edges shared by four triangles,
  flipped triangles, zero-thickness fins, overlapping shells): it disagreed with ray-parity on
  up to 0.7 % of the points near a link, the winding number on none of 16000.
* ``coal.Sphere(0.0)`` is accepted and behaves as a point (distance 0 on a vertex).
* A sphere of radius r > 0 overlapping a mesh gets a negative value that is not its penetration:
  -0.020 m for r = 0.2 m with its centre 5.36 cm from the forearm's surface (d - r = -0.146 m),
  -0.0080 m for r = 0.01 m centred on a vertex (-0.01 m). So obstacles are queried as points and
  their radius subtracted: for a ball B(c, r) and a solid S with signed distance sd_S, the
  distance between their surfaces is sd_S(c) - r exactly whenever that is >= 0; below 0 its
  magnitude is how deep the ball reaches into S along the centre's nearest direction.
* Convex primitives (box, cylinder, ...) get a signed distance from coal itself (GJK, then EPA
  inside): -0.05 m at the centre of a 0.1 m box.
* A ``coal.DistanceResult`` keeps the smallest distance it has seen: it must be cleared before
  each call, else a later, farther obstacle reads the earlier, nearer distance.
* ``coal.ComputeDistance`` keeps bare pointers to its two shapes: they must outlive it (a
  temporary ``coal.Sphere`` passed to it crashes the interpreter at the first call).

Positions are in m in the world frame, joint values in rad (m for prismatic joints).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.errors import LamicError
from pipeline.robots import UrdfArm

# Meshes read once per process: a second arm of the same URDF (another joint order, another
# base) loads in ~10 ms instead of ~1 s. The meshes are never modified, so they can be shared.
_MESH_LOADER = None
# points x triangles per block of the winding-number evaluation (~30 MB of float64 per array)
_BLOCK = 400_000


def _mesh_loader():
    global _MESH_LOADER
    if _MESH_LOADER is None:
        import coal

        _MESH_LOADER = coal.CachedMeshLoader()
    return _MESH_LOADER


def package_dirs(urdf: Path) -> list[str]:
    """Where ``package://`` mesh names of ``urdf`` are looked for: every folder above it, nearest first.

    pinocchio resolves ``package://P/rest`` to ``D/P/rest`` for the first package dir D that holds
    it. icub-models installs ``<share>/iCub/robots/<model>/model.urdf`` and names its meshes
    ``package://iCub/meshes/simmechanics/...`` (in ``<share>/iCub/meshes``), so the URDF's third
    folder up, ``<share>``, resolves them; offering every folder above also covers a URDF kept
    anywhere else inside its package. Nothing is ever downloaded.
    """
    return [str(p) for p in Path(urdf).resolve().parents]


def winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Generalised winding number of a triangle mesh around each point.

    Parameters
    ----------
    points : ndarray, shape (P, 3)
    triangles : ndarray, shape (T, 3, 3)
        The corners of each triangle, in the points' frame.

    Returns
    -------
    ndarray, shape (P,)
        The triangles' signed solid angles summed, over 4 pi: +-1 inside a closed mesh (the sign is
        its orientation), 0 outside. The solid angle of a triangle (a, b, c) seen from the origin
        is 2 atan2(a . (b x c), |a||b||c| + (a.b)|c| + (b.c)|a| + (c.a)|b|) (Van Oosterom and
        Strackee 1983).
    """
    out = np.empty(len(points))
    rows = max(1, _BLOCK // len(triangles))
    for start in range(0, len(points), rows):
        rel = triangles[None] - points[start:start + rows, None, None]  # (p, T, 3, 3)
        a, b, c = rel[:, :, 0], rel[:, :, 1], rel[:, :, 2]
        la, lb, lc = (np.sqrt(np.einsum("ptk,ptk->pt", v, v)) for v in (a, b, c))
        triple = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
        below = (la * lb * lc + np.einsum("ptk,ptk->pt", a, b) * lc + np.einsum("ptk,ptk->pt", b, c) * la
                 + np.einsum("ptk,ptk->pt", c, a) * lb)
        # sum of (solid angle / 2), over 2 pi
        out[start:start + rows] = np.arctan2(triple, below).sum(axis=1) / (2.0 * np.pi)
    return out


class _Mesh:
    """A link's mesh, for the sign of a distance: its triangles, bounding box and convex hull in
    its geometry's frame (pinocchio has applied the URDF's mesh scale to the vertices)."""

    def __init__(self, shape, point):
        import coal

        vertices = np.array(shape.vertices(), dtype=float)
        faces = np.array([[t[0], t[1], t[2]] for t in (shape.tri_indices(i) for i in range(shape.num_tris))])
        self.triangles = vertices[faces]  # (T, 3, 3)
        self.low, self.high = vertices.min(axis=0), vertices.max(axis=0)
        # qhull's "Qt" (triangulated output) is what coal asks for when the hull keeps its faces
        self.hull = coal.Convex.convexHull(list(vertices), True, "Qt")
        self.point = point  # ComputeDistance keeps pointers to both shapes
        self.hull_distance = coal.ComputeDistance(self.hull, point)


class NoGeometry(LamicError):
    """The URDF gives none of the arm's moving links collision geometry: there is nothing to measure."""


class ArmClearance:
    """Distances from the links an arm's joints move to spherical obstacles, over a motion.

    Parameters
    ----------
    arm : pipeline.robots.UrdfArm
        The arm; its URDF's collision geometry is read, reduced with the arm's locked joints at
        their posture, and placed in the world by the arm's base transform.

    Attributes
    ----------
    link_names : tuple of str, length L
        The links that some active joint moves and that carry collision geometry, in the URDF's
        order. For iCubGazeboV2_5's right arm: r_shoulder_1, r_shoulder_2, r_shoulder_3,
        r_upper_arm, r_elbow_1, r_forearm, r_wrist_1, r_hand (the model has no finger links:
        the hand is one closed mesh of 364 triangles). The rest of the robot (legs, torso, chest,
        head, the other arm) is left out: no active joint moves it.

    One instance reuses its pinocchio data and coal query objects: it is not for several threads.
    """

    def __init__(self, arm: UrdfArm):
        import coal
        import pinocchio as pin

        if not isinstance(arm, UrdfArm):
            raise LamicError(f"clearance needs a URDF arm, not a {type(arm).__name__}")
        self._pin = pin
        try:
            full_geometry = pin.buildGeomFromUrdf(arm._full_model, str(arm._urdf), pin.GeometryType.COLLISION,
                                                  package_dirs=package_dirs(arm._urdf), mesh_loader=_mesh_loader())
        except (ValueError, RuntimeError) as err:
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise LamicError(f"{arm._urdf}: its collision geometry cannot be read: {first}") from None
        # Choice: reduce the geometry with the model rather than place it on the full model at the
        # locked posture. buildReducedModel's geometry overload re-attaches each geometry of a locked
        # body to its nearest moving ancestor with the placement composed at the reference posture,
        # so that forward kinematics runs over the n active joints only (7 instead of the iCub's
        # 32), and the model it returns is the very one UrdfArm built from the same lock list and
        # posture (checked below): q means here what it means in the arm's FK.
        if arm._lock_ids:
            model, geometry = pin.buildReducedModel(arm._full_model, full_geometry, arm._lock_ids, arm._reference)
        else:
            model, geometry = arm._full_model, full_geometry
        if not model == arm._model:
            raise RuntimeError("the reduced model of the collision geometry differs from the arm's")

        # a geometry left on the universe (joint 0) is fixed: no active joint moves it
        kept = [g for g in geometry.geometryObjects if g.parentJoint != 0]
        owners = [model.frames[g.parentFrame].name for g in kept]
        self.link_names = tuple(dict.fromkeys(owners))
        if not self.link_names:
            raise NoGeometry(f"{arm._urdf}: no link that robot.joints move has collision geometry")
        self._link_of = np.array([self.link_names.index(name) for name in owners])  # geometry -> link

        self._model = model
        self._data = model.createData()
        self._geometry = pin.GeometryModel()
        for g in kept:
            self._geometry.addGeometryObject(g)
        self._geometry_data = pin.GeometryData(self._geometry)
        self._index = arm._index
        self._natural = arm._natural
        self._q = pin.neutral(model)
        self._rotation = arm._rotation
        self._offset = arm._offset

        # One coal query per geometry against a point (a sphere of radius 0, see the module's
        # notes), the geometry at the origin and the point in the geometry's frame. The query
        # objects are made once; ComputeDistance keeps pointers to self._point and the geometries,
        # which self holds.
        self._point = coal.Sphere(0.0)
        self._calls = [coal.ComputeDistance(g.geometry, self._point) for g in kept]
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._origin = coal.Transform3s()
        self._at = coal.Transform3s()
        # the meshes, whose distances are signed here; None for a convex primitive, signed by coal
        self._meshes: list[_Mesh | None] = []
        for g in kept:
            shape = g.geometry
            if not isinstance(shape, coal.BVHModelBase):
                self._meshes.append(None)
            elif shape.getModelType() != coal.BVH_MODEL_TRIANGLES:
                raise LamicError(f"{arm._urdf}: the collision geometry {g.name!r} is not a triangle mesh")
            else:
                self._meshes.append(_Mesh(shape, self._point))

    def distances(self, q: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
        """The distance between each link's collision surface and each obstacle's surface, per step.

        Parameters
        ----------
        q : ndarray, shape (K, n)
            rad; the arm's configurations, in the arm's joint order (``arm.joint_names``).
        centres : ndarray, shape (K, M, 3)
            m, world frame; each obstacle's centre at each step (a moving obstacle moves).
        radii : ndarray, shape (M,)
            m, >= 0; 0 is a point.

        Returns
        -------
        ndarray, shape (K, L, M)
            m; for link l (``link_names[l]``) and obstacle m at step k, sd(c) - r: sd the signed
            distance of the obstacle's centre to the link's collision geometry (negative inside;
            the smallest over the link's geometries if it has several), r the obstacle's radius.
            Positive: clear; 0: touching; negative: overlapping.
        """
        q = np.ascontiguousarray(q, dtype=float)  # pinocchio reads each row as one vector
        centres = np.asarray(centres, dtype=float)
        radii = np.asarray(radii, dtype=float)
        if q.ndim != 2 or q.shape[1] != len(self._index):
            raise ValueError(f"q has shape {q.shape}; need (K, {len(self._index)})")
        n_steps = q.shape[0]
        if centres.ndim != 3 or centres.shape[0] != n_steps or centres.shape[2] != 3:
            raise ValueError(f"centres has shape {centres.shape}; need ({n_steps}, M, 3)")
        n_obstacles = centres.shape[1]
        if radii.shape != (n_obstacles,) or not np.all(np.isfinite(radii) & (radii >= 0)):
            raise ValueError(f"radii has shape {radii.shape}; need ({n_obstacles},), finite and >= 0")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(centres))):
            raise ValueError("q and centres must be finite")
        n_geometries = len(self._calls)

        # Distances do not change under a rigid motion: rather than place every geometry in the
        # world, bring the centres into the URDF root's frame, c_root = R^T (c - o) (as row vectors,
        # (c - o) R), and from there into each geometry's frame.
        root = (centres - self._offset) @ self._rotation
        rotations = np.empty((n_steps, n_geometries, 3, 3))
        translations = np.empty((n_steps, n_geometries, 3))
        pin, model, data = self._pin, self._model, self._data
        geometry, geometry_data = self._geometry, self._geometry_data
        placements = geometry_data.oMg
        q_full = self._q
        for k in range(n_steps):
            if self._natural:
                q_full = q[k]
            else:
                q_full[self._index] = q[k]
            # forward kinematics, then oMg = oMi[parent joint] * placement for each kept geometry
            pin.updateGeometryPlacements(model, data, geometry, geometry_data, q_full)
            for j in range(n_geometries):
                placement = placements[j]
                rotations[k, j] = placement.rotation
                translations[k, j] = placement.translation
        # p = R_g^T (c_root - t_g), shape (K, G, M, 3)
        local = np.einsum("kgji,kgmj->kgmi", rotations, root[:, None] - translations[:, :, None])

        signed = np.empty((n_steps, n_geometries, n_obstacles))
        result, request, origin, at = self._result, self._request, self._origin, self._at
        for j, (call, mesh) in enumerate(zip(self._calls, self._meshes)):
            points = local[:, j]
            # a point outside a mesh's bounding box, or else outside its convex hull, is outside it
            boxed = np.zeros((n_steps, n_obstacles), bool) if mesh is None else \
                np.all((points >= mesh.low) & (points <= mesh.high), axis=-1)
            hulled = np.zeros((n_steps, n_obstacles), bool)
            for k in range(n_steps):
                for m in range(n_obstacles):
                    at.setTranslation(points[k, m])
                    result.clear()  # it keeps its smallest distance otherwise
                    signed[k, j, m] = call(origin, at, request, result)
                    if boxed[k, m]:
                        result.clear()
                        hulled[k, m] = mesh.hull_distance(origin, at, request, result) <= 0.0
            hulled &= signed[:, j] > 0  # a point on the surface needs no sign
            if np.any(hulled):
                inside = np.abs(winding_numbers(points[hulled], mesh.triangles)) > 0.5
                row = signed[:, j]
                row[hulled] = np.where(inside, -row[hulled], row[hulled])

        if n_geometries > len(self.link_names):  # a link with several geometries: its nearest one
            signed = np.stack([signed[:, self._link_of == i].min(axis=1) for i in range(len(self.link_names))], axis=1)
        return signed - radii
