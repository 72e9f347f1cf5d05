"""A scene built as a pybullet world, rendered as RGB-D + instance masks from agent poses.

Why pybullet: it runs headless everywhere (``ER_TINY_RENDERER`` is a CPU rasteriser, no
GPU or display needed), gives a z-buffer and a per-body segmentation mask in one call,
and its collision world answers ray casts for visibility checks.

Geometry (metres, z up, as in the scene file):

- the floor is a slab whose top is z = 0, covering the scene bounds plus a margin;
- each wall is a box of the segment's length (no end caps, so doorway gaps keep their
  width) x ``thickness_m`` x ``wall_height_m``, centred on the segment;
- an optional ceiling slab on top of the walls (off by default: above the walls a
  horizontal camera then sees background, RGB white and depth 0 = "no reading", instead
  of ceiling points that a mapper would have to filter out by height);
- each object is ONE multi-body (a shapeless base at the object's box centre and yaw,
  one fixed link per part at its offset), so the segmentation mask, which reports the
  body, identifies the object. Cylinders and spheres are unit meshes scaled to the
  part's full extents: a cylinder with unequal diameters becomes elliptic and a sphere
  with unequal extents an ellipsoid, exactly the part's box-inscribed shape.

Floor, ceiling and walls are drawn as tiled meshes (see :mod:`services.sim.meshes`) but
collide as the boxes above; both describe the same surfaces.

Each :class:`SimWorld` owns its own ``DIRECT`` physics client, and every pybullet call
names it, so several worlds in one process never see each other's bodies.
"""

from __future__ import annotations

import importlib.util
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from hsgnav.scene.model import Part, Scene, SceneObject
from services.sim import meshes
from services.sim.camera import CameraProfile


def _quiet_import_pybullet():
    """pybullet, imported with its "pybullet build time" banner (a C print to stderr in
    every process that loads it; issue 27) sent to /dev/null."""
    import contextlib
    import ctypes
    import os
    import sys

    sys.stderr.flush()
    saved, devnull = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        import pybullet
    finally:
        with contextlib.suppress(OSError, AttributeError):   # C's buffers, still to /dev/null
            ctypes.CDLL(None).fflush(None)
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)
    return pybullet


p = _quiet_import_pybullet()

RENDERERS = ("tiny", "egl")
# pybullet's EGL plugin keeps one GL context per process: closing one of two live EGL
# worlds destroys it under the other, whose next render segfaults. So: one at a time.
_live_egl_clients: set[int] = set()
_IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class RenderSettings:
    """How the world looks; none of this changes geometry, depth or the instance mask.

    Lighting: a fixed directional light from above and to one side, with a high ambient
    term and no shadows, so a part's colour reads the same from every side (a VLM that
    is told "the blue sofa" must see blue), while faces still differ enough in shade to
    show shape. Shadows roughly triple the render time and darken colours, so they are off.

    ``renderer``: ``"tiny"`` (CPU, default, deterministic) or ``"egl"``
    (``ER_BULLET_HARDWARE_OPENGL`` through pybullet's EGL plugin: a GPU where there is
    one, Mesa's llvmpipe otherwise). EGL allows one live world per process (the plugin
    shares one GL context); tiny worlds are unlimited.
    """

    renderer: str = "tiny"
    shadow: bool = False
    light_direction: tuple[float, float, float] = (0.35, 0.55, 1.0)
    light_ambient: float = 0.75
    light_diffuse: float = 0.30
    light_specular: float = 0.0
    near_m: float = 0.05
    far_m: float | None = None  # None: the scene's diagonal plus a margin
    with_ceiling: bool = False
    floor_rgb: tuple[float, float, float] = (0.60, 0.52, 0.42)
    wall_rgb: tuple[float, float, float] = (0.86, 0.85, 0.81)
    ceiling_rgb: tuple[float, float, float] = (0.95, 0.95, 0.94)
    round_segments: int = 16  # facets of round parts; 24 costs ~20% more on dense 320x240
    tile_m: float = 2.0  # floor/ceiling tiles and wall strips (render speed, see meshes.py)

    def __post_init__(self) -> None:
        if self.renderer not in RENDERERS:
            raise ValueError(f"renderer must be one of {RENDERERS}, got '{self.renderer}'")
        if self.near_m <= 0.0 or (self.far_m is not None and self.far_m <= self.near_m):
            raise ValueError(f"need 0 < near_m < far_m, got {self.near_m}, {self.far_m}")
        if self.tile_m <= 0.0:
            raise ValueError(f"tile_m must be > 0, got {self.tile_m}")
        if self.round_segments < 6:
            raise ValueError(f"round_segments must be >= 6, got {self.round_segments}")


@dataclass(frozen=True)
class Frame:
    """One observation.

    ``rgb`` uint8 [H, W, 3]; ``depth_m`` float32 [H, W], metric depth along the optical
    axis, 0.0 where there is no reading (nothing hit, or outside the camera's depth
    range, as habitat's depth sensor reports); ``instance_id`` int32 [H, W], 0 for
    background/floor/walls/ceiling and k + 1 for ``scene.objects[k]``;
    ``world_T_camera`` float64 [4, 4], the optical frame's pose (OpenCV axes).
    """

    rgb: np.ndarray
    depth_m: np.ndarray
    instance_id: np.ndarray
    world_T_camera: np.ndarray


class SimWorld:
    """A scene loaded into its own pybullet client; renders frames from agent poses."""

    def __init__(self, scene: Scene, camera: CameraProfile | None = None,
                 settings: RenderSettings | None = None) -> None:
        self.scene = scene
        self.camera = camera or CameraProfile()
        self.settings = settings or RenderSettings()
        self.object_index_to_id: list[str] = [o.id for o in scene.objects]
        self._mesh_dir: Path | None = None
        self._mesh_files: dict[int, Path] = {}
        self._mesh_keepalive: list[meshes.Mesh] = []
        self._client: int | None = p.connect(p.DIRECT)
        try:
            self._plugin_id = self._load_renderer()
            self._body_to_instance: dict[int, int] = {}
            self._object_bodies: list[int] = []
            self._build()
            self._prepare_render()
        except BaseException:
            self.close()
            raise

    # -- lifecycle ----------------------------------------------------------------------

    @property
    def client_id(self) -> int:
        """The pybullet physics client id (for ray casts or debugging; do not disconnect)."""
        if self._client is None:
            raise RuntimeError("SimWorld is closed")
        return self._client

    @property
    def closed(self) -> bool:
        return self._client is None

    def close(self) -> None:
        """Disconnect the client; idempotent."""
        mesh_dir, self._mesh_dir = getattr(self, "_mesh_dir", None), None
        if mesh_dir is not None:
            shutil.rmtree(mesh_dir, ignore_errors=True)
        client, self._client = getattr(self, "_client", None), None
        if client is not None and p.isConnected(physicsClientId=client):
            if getattr(self, "_plugin_id", -1) >= 0:
                p.unloadPlugin(self._plugin_id, physicsClientId=client)
            p.disconnect(physicsClientId=client)
        _live_egl_clients.discard(client)

    def __enter__(self) -> SimWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        # A world dropped without close() must not leak its client for the process's life.
        try:
            self.close()
        except Exception:
            pass

    # -- queries ------------------------------------------------------------------------

    def object_id_of(self, instance_id: int) -> str | None:
        """The scene object id behind a mask value, None for 0 (background/structure)."""
        if instance_id == 0:
            return None
        return self.object_index_to_id[instance_id - 1]

    def body_of_object(self, object_index: int) -> int:
        """The pybullet body id of ``scene.objects[object_index]``."""
        return self._object_bodies[object_index]

    def cast_rays(self, from_m: np.ndarray, to_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray casts against the collision world (same geometry as the render).

        ``from_m``, ``to_m``: [N, 3] world points. Returns (instance_id int32 [N], 0 where
        a ray hit structure and -1 where it hit nothing; hit_fraction float64 [N] along the
        segment, 1.0 for no hit). For view-point visibility checks.
        """
        from_m = np.asarray(from_m, dtype=float).reshape(-1, 3)
        to_m = np.asarray(to_m, dtype=float).reshape(-1, 3)
        ids = np.full(len(from_m), -1, dtype=np.int32)
        fractions = np.ones(len(from_m))
        batch = p.MAX_RAY_INTERSECTION_BATCH_SIZE
        for start in range(0, len(from_m), batch):
            hits = p.rayTestBatch(from_m[start:start + batch].tolist(),
                                  to_m[start:start + batch].tolist(),
                                  physicsClientId=self.client_id)
            for i, hit in enumerate(hits, start):
                if hit[0] >= 0:
                    ids[i] = self._body_to_instance.get(hit[0], 0)
                    fractions[i] = hit[2]
        return ids, fractions

    # -- rendering ----------------------------------------------------------------------

    def render(self, x_m: float, y_m: float, yaw_rad: float) -> Frame:
        """The frame seen by an agent at (x, y) facing yaw (0 = +x, counter-clockwise)."""
        cam = self.camera
        client = self.client_id
        eye = (x_m, y_m, cam.height_m)
        target = (x_m + math.cos(yaw_rad), y_m + math.sin(yaw_rad), cam.height_m)
        view = p.computeViewMatrix(eye, target, (0.0, 0.0, 1.0), physicsClientId=client)
        _, _, rgba, zbuf, seg = p.getCameraImage(
            cam.width_px, cam.height_px, view, self._projection,
            physicsClientId=client, **self._image_kwargs)
        rgba = np.asarray(rgba, dtype=np.uint8).reshape(cam.height_px, cam.width_px, 4)
        zbuf = np.asarray(zbuf, dtype=np.float32).reshape(cam.height_px, cam.width_px)
        seg = np.asarray(seg, dtype=np.int32).reshape(cam.height_px, cam.width_px)
        return Frame(
            rgb=cv2.cvtColor(rgba, cv2.COLOR_RGBA2RGB),  # ~50x faster than a numpy slice copy
            depth_m=self._linear_depth(zbuf),
            instance_id=self._instance_ids(seg),
            world_T_camera=cam.world_T_camera(x_m, y_m, yaw_rad),
        )

    def _instance_ids(self, seg: np.ndarray) -> np.ndarray:
        """Body ids -> instance ids. Objects are built first, so scene.objects[k] is body k
        and its id is k + 1; structure bodies (>= n) and nothing (-1) become 0."""
        ids = seg + np.int32(1)
        np.multiply(ids, ids <= len(self._object_bodies), out=ids)
        return ids

    def _linear_depth(self, zbuf: np.ndarray) -> np.ndarray:
        """OpenGL z-buffer [0, 1] -> metric depth along the optical axis, 0 = no reading.

        In float32, in place: the error at 5 m is ~0.1 mm, far below a depth sensor's.
        """
        near, far = self.settings.near_m, self._far_m
        depth = zbuf * np.float32(-(far - near))
        depth += np.float32(far)
        np.divide(np.float32(far * near), depth, out=depth)
        cam = self.camera
        depth[(depth < cam.min_depth_m) | (depth > cam.max_depth_m)] = 0.0
        return depth

    def _prepare_render(self) -> None:
        """Everything per-frame that does not depend on the pose, computed once."""
        cam, s = self.camera, self.settings
        if s.far_m is not None:
            self._far_m = float(s.far_m)
        else:
            x0, y0, x1, y1 = self.scene.bounds_xy()
            self._far_m = float(math.hypot(x1 - x0, y1 - y0, self.scene.wall_height_m) + 2.0)
        self._far_m = max(self._far_m, cam.max_depth_m + 1.0)
        self._projection = projection_matrix(cam, s.near_m, self._far_m, s.renderer)
        renderer = p.ER_TINY_RENDERER if s.renderer == "tiny" else p.ER_BULLET_HARDWARE_OPENGL
        self._image_kwargs: dict[str, Any] = dict(
            renderer=renderer, shadow=int(s.shadow), lightDirection=list(s.light_direction),
            lightColor=[1.0, 1.0, 1.0], lightAmbientCoeff=s.light_ambient,
            lightDiffuseCoeff=s.light_diffuse, lightSpecularCoeff=s.light_specular,
            # Body ids only: every link of an object reports its body, which is the object.
            flags=0)

    def _load_renderer(self) -> int:
        if self.settings.renderer != "egl":
            return -1
        if _live_egl_clients:
            raise RuntimeError("another SimWorld with renderer 'egl' is open in this process; "
                               "pybullet's EGL plugin supports one at a time")
        spec = importlib.util.find_spec("eglRenderer")  # ships with the pybullet wheel
        if spec is None or spec.origin is None:
            raise RuntimeError("renderer 'egl' needs pybullet's eglRenderer module")
        plugin = p.loadPlugin(spec.origin, "_eglRendererPlugin", physicsClientId=self._client)
        if plugin < 0:
            raise RuntimeError("could not load pybullet's EGL renderer plugin")
        _live_egl_clients.add(self.client_id)
        return plugin

    # -- building -----------------------------------------------------------------------

    def _build(self) -> None:
        """Objects, then walls, then floor (and ceiling): the tiny renderer draws bodies in
        creation order and only shades a pixel that passes the depth test, so drawing
        the near, small things first lets the big surfaces behind them be rejected
        cheaply (about 10% faster than floor-first on house scenes)."""
        s, scene = self.settings, self.scene
        for index, obj in enumerate(scene.objects):
            body = self._add_object(obj)
            if body != index:  # _instance_ids relies on it; a fresh client counts from 0
                raise RuntimeError(f"object {obj.id} became body {body}, expected {index}")
            self._body_to_instance[body] = index + 1
            self._object_bodies.append(body)
        h = scene.wall_height_m
        for wall in scene.walls:
            (ax, ay), (bx, by) = wall.a, wall.b
            length = math.hypot(bx - ax, by - ay)
            self._add_static(meshes.wall_slab(length, wall.thickness_m, h, s.tile_m),
                             s.wall_rgb, (length / 2, wall.thickness_m / 2, h / 2),
                             ((ax + bx) / 2, (ay + by) / 2, h / 2),
                             yaw_rad=math.atan2(by - ay, bx - ax), mesh_z_m=-h / 2)
        # Floor and ceiling: slabs for rays, one tiled face each to look at.
        x0, y0, x1, y1 = scene.bounds_xy()
        margin_m, slab_m = 1.0, 0.02
        hx, hy = (x1 - x0) / 2 + margin_m, (y1 - y0) / 2 + margin_m
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        self._add_static(meshes.horizontal_grid(-hx, -hy, hx, hy, slab_m / 2, s.tile_m),
                         s.floor_rgb, (hx, hy, slab_m / 2), (cx, cy, -slab_m / 2))
        if s.with_ceiling:
            self._add_static(
                meshes.horizontal_grid(-hx, -hy, hx, hy, -slab_m / 2, s.tile_m, False),
                s.ceiling_rgb, (hx, hy, slab_m / 2), (cx, cy, h + slab_m / 2))

    def _add_static(self, mesh: meshes.Mesh, rgb: tuple[float, float, float],
                    half_extents: tuple[float, float, float],
                    centre_m: tuple[float, float, float], *, yaw_rad: float = 0.0,
                    mesh_z_m: float = 0.0) -> int:
        """A structure body at a box centre: its mesh to look at, the box to cast rays on.

        ``mesh_z_m`` shifts the mesh in the body frame (a wall mesh starts at z = 0).
        """
        client = self.client_id
        visual = self._mesh_visual(mesh, [*rgb, 1.0], frame_z_m=mesh_z_m)
        collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half_extents,
                                           physicsClientId=client)
        return p.createMultiBody(0.0, collision, visual, centre_m, _yaw_quat(yaw_rad),
                                 physicsClientId=client)

    def _add_object(self, obj: SceneObject) -> int:
        client = self.client_id
        visuals, collisions, offsets = [], [], []
        for part in obj.effective_parts():
            visual, collision = self._part_shapes(part)
            visuals.append(visual)
            collisions.append(collision)
            offsets.append(part.offset)
        n = len(visuals)
        return p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1,
            basePosition=obj.position, baseOrientation=_yaw_quat(obj.yaw_rad),
            linkMasses=[0.0] * n, linkCollisionShapeIndices=collisions,
            linkVisualShapeIndices=visuals, linkPositions=offsets,
            linkOrientations=[_IDENTITY_QUAT] * n,
            linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n,
            linkInertialFrameOrientations=[_IDENTITY_QUAT] * n,
            linkParentIndices=[0] * n, linkJointTypes=[p.JOINT_FIXED] * n,
            linkJointAxis=[(0.0, 0.0, 1.0)] * n, physicsClientId=client)

    def _mesh_visual(self, mesh: meshes.Mesh, rgba: list[float], *,
                     scale: list[float] | None = None, frame_z_m: float = 0.0) -> int:
        """A visual shape from a mesh: in memory for the tiny renderer, a file for EGL.

        pybullet's EGL plugin cannot take in-memory vertices (it tries to read a file
        and crashes), so for it each mesh is written once as a Wavefront .obj into a
        temporary folder this world removes on close.
        """
        kwargs: dict[str, Any] = dict(
            rgbaColor=rgba, meshScale=scale or [1.0, 1.0, 1.0],
            visualFramePosition=[0.0, 0.0, frame_z_m], physicsClientId=self.client_id)
        if self.settings.renderer == "tiny":
            vertices, normals, indices = mesh
            return p.createVisualShape(p.GEOM_MESH, vertices=vertices, normals=normals,
                                       indices=indices, **kwargs)
        if self._mesh_dir is None:
            self._mesh_dir = Path(tempfile.mkdtemp(prefix="hsgnav-sim-"))
        path = self._mesh_files.get(id(mesh))
        if path is None:
            path = self._mesh_dir / f"mesh{len(self._mesh_files)}.obj"
            _write_obj(mesh, path)
            self._mesh_files[id(mesh)] = path
            self._mesh_keepalive.append(mesh)  # id() stays unique while we hold it
        return p.createVisualShape(p.GEOM_MESH, fileName=str(path), **kwargs)

    def _part_shapes(self, part: Part) -> tuple[int, int]:
        client = self.client_id
        rgba = [*part.color_rgb, 1.0]
        half = [v / 2 for v in part.size]
        if part.shape == "box":
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=rgba,
                                         physicsClientId=client)
            collision = p.createCollisionShape(p.GEOM_BOX, halfExtents=half,
                                               physicsClientId=client)
            return visual, collision
        mesh = meshes.unit_shape(part.shape, self.settings.round_segments)
        visual = self._mesh_visual(mesh, rgba, scale=half)
        vertices = mesh[0]
        # Convex hull of the scaled mesh: cylinders and ellipsoids are convex.
        collision = p.createCollisionShape(p.GEOM_MESH, vertices=vertices, meshScale=half,
                                           physicsClientId=client)
        return visual, collision


def projection_matrix(camera: CameraProfile, near_m: float, far_m: float,
                      renderer: str = "tiny") -> list[float]:
    """OpenGL projection (column-major, as pybullet takes it) matching ``intrinsics()``.

    The symmetric frustum of ``computeProjectionMatrixFOV(vfov, aspect, ...)``, plus a
    sub-pixel shift for the tiny renderer: it samples pixel (u, v) at the pixel's corner
    rather than its centre (x = u, and y = v + 1 after pybullet flips rows), so without
    the shift its image is off by half a pixel from the pinhole model, i.e. from
    cx = (W - 1) / 2, cy = (H - 1) / 2. OpenGL (EGL) samples pixel centres already.
    """
    f = 1.0 / math.tan(math.radians(camera.vfov_deg) / 2)
    shift_x = shift_y = 0.0
    if renderer == "tiny":
        # x_ndc = P00 * x / -z - P02: move the sampled point by half a pixel (2/W per px).
        shift_x, shift_y = 1.0 / camera.width_px, 1.0 / camera.height_px
    return [
        f / camera.aspect, 0.0, 0.0, 0.0,
        0.0, f, 0.0, 0.0,
        shift_x, shift_y, (far_m + near_m) / (near_m - far_m), -1.0,
        0.0, 0.0, 2.0 * far_m * near_m / (near_m - far_m), 0.0,
    ]


def _write_obj(mesh: meshes.Mesh, path: Path) -> None:
    vertices, normals, indices = mesh
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}"
              for a, b, c in zip(*(iter(i + 1 for i in indices),) * 3, strict=True)]
    path.write_text("\n".join(lines) + "\n", encoding="ascii")


def _yaw_quat(yaw_rad: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw_rad / 2), math.cos(yaw_rad / 2))
