"""SimWorld renders what the scene file says: metric depth, instance ids, colours, poses.

Most checks go through geometry rather than stored images: a pixel's depth,
back-projected with the camera's intrinsics and pose, must land on the surface the
scene file puts there. That ties the renderer, the depth linearisation, the intrinsics
and the pose convention together, so a half-pixel or a mirrored axis shows up.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from hsgnav.errors import FormatError
from hsgnav.scene import Scene, load_scene, parse_scene
from services.sim.camera import CameraProfile
from services.sim.world import Frame, RenderSettings, SimWorld

ROOT = Path(__file__).resolve().parents[1]
TWO_ROOMS = ROOT / "tests" / "data" / "two_rooms.scene.json"
SOFA, PLANT, BED = 1, 2, 3  # instance ids: scene.objects index + 1


@pytest.fixture(scope="module")
def scene() -> Scene:
    return load_scene(TWO_ROOMS)


@pytest.fixture(scope="module")
def world(scene):
    with SimWorld(scene) as w:
        yield w


def backproject(frame: Frame, camera: CameraProfile, mask: np.ndarray) -> np.ndarray:
    """World points [N, 3] of the masked pixels that have a depth reading."""
    fx, fy, cx, cy = camera.intrinsics()
    v, u = np.nonzero(mask & (frame.depth_m > 0))
    z = frame.depth_m[v, u].astype(np.float64)
    pts_cam = np.stack([(u - cx) / fx * z, (v - cy) / fy * z, z, np.ones_like(z)])
    return (frame.world_T_camera @ pts_cam)[:3].T


def in_object_frame(points_m: np.ndarray, obj) -> np.ndarray:
    c, s = math.cos(obj.yaw_rad), math.sin(obj.yaw_rad)
    d = points_m - np.asarray(obj.position)
    return np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)


# -- camera -----------------------------------------------------------------------------


def test_camera_profile_defaults_and_intrinsics():
    cam = CameraProfile()
    assert (cam.width_px, cam.height_px, cam.hfov_deg, cam.height_m) == (640, 480, 79.0, 0.88)
    assert (cam.min_depth_m, cam.max_depth_m) == (0.5, 5.0)
    fx, fy, cx, cy = cam.intrinsics()
    assert fx == pytest.approx(320 / math.tan(math.radians(39.5)))
    assert fy == fx and (cx, cy) == (319.5, 239.5)
    # vfov and fy describe the same pinhole: the top row's ray is vfov/2 above the axis.
    assert math.degrees(2 * math.atan((cam.height_px / 2) / fy)) == pytest.approx(cam.vfov_deg)
    assert cam.vfov_deg == pytest.approx(63.5, abs=0.1)
    assert np.allclose(cam.intrinsics_matrix(), [[fx, 0, cx], [0, fy, cy], [0, 0, 1]])


def test_camera_profile_dict_round_trip_and_errors():
    cam = CameraProfile(width_px=320, height_px=240)
    assert CameraProfile.from_dict(cam.to_dict()) == cam
    assert CameraProfile.from_dict({"hfov_deg": 90, "future_field": 1}).hfov_deg == 90.0
    with pytest.raises(FormatError, match=r"camera\.width_px"):
        CameraProfile.from_dict({"width_px": 64.5})
    with pytest.raises(FormatError, match="min_depth_m"):
        CameraProfile.from_dict({"min_depth_m": 6.0})


def test_world_T_camera_axes():
    pose = CameraProfile().world_T_camera(1.0, 2.0, math.pi / 2)
    assert np.allclose(pose[:3, 3], [1.0, 2.0, 0.88])
    assert np.allclose(pose[:3, 2], [0, 1, 0], atol=1e-12)  # optical z = forward = +y
    assert np.allclose(pose[:3, 0], [1, 0, 0], atol=1e-12)  # optical x = right = +x
    assert np.allclose(pose[:3, 1], [0, 0, -1])  # optical y = down


# -- depth ------------------------------------------------------------------------------


def test_depth_of_the_wall_ahead(world):
    frame = world.render(1.5, 1.5, 0.0)
    cam = world.camera
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (480, 640)
    assert frame.rgb.dtype == np.uint8 and frame.rgb.shape == (480, 640, 3)
    assert frame.instance_id.dtype == np.int32 and frame.instance_id.shape == (480, 640)
    fx, _, cx, cy = cam.intrinsics()
    u = int(cx + 100)  # ray meets x = 4.95 at y = 1.5 - 100 / fx * 3.45 = 0.61: wall (5,0)-(5,1.5)
    assert frame.depth_m[int(cy), u] == pytest.approx(5.0 - 0.05 - 1.5, abs=0.05)
    assert frame.instance_id[int(cy), u] == 0
    d = frame.depth_m
    assert not np.any((d > 0) & (d < cam.min_depth_m)) and not np.any(d > cam.max_depth_m)


def test_depth_outside_range_reads_zero(world):
    cam = world.camera
    _, _, cx, cy = cam.intrinsics()
    v, u = int(cy), int(cx)
    near = world.render(0.3, 2.0, math.pi)  # wall face x = 0.05 is 0.25 m ahead
    assert near.depth_m[v, u] == 0.0
    far = world.render(0.5, 2.0, 0.0)  # through the door to x = 8.95: 8.45 m
    assert far.depth_m[v, u] == 0.0
    # The bed's front face (x = 7.0) at 6.5 m is also too far to read, but still seen.
    assert BED in far.instance_id


def test_backprojection_lands_on_the_wall_plane(world):
    """Intrinsics, pose and depth agree: pixels of the x = 5 wall come back at x = 4.95."""
    frame = world.render(1.5, 1.5, 0.0)
    _, _, cx, cy = world.camera.intrinsics()
    mask = np.zeros_like(frame.instance_id, dtype=bool)
    mask[int(cy) - 120:int(cy) + 80, int(cx) + 60:int(cx) + 150] = True
    points = backproject(frame, world.camera, mask)
    assert len(points) > 10_000
    assert np.allclose(points[:, 0], 4.95, atol=0.005)
    assert np.all((points[:, 1] > 0.0) & (points[:, 1] < 1.5))
    floor = np.zeros_like(mask)
    floor[-30:, :] = True  # bottom rows see the floor
    assert np.allclose(backproject(frame, world.camera, floor)[:, 2], 0.0, atol=0.005)


def test_principal_point_to_a_tenth_of_a_pixel():
    """An oblique wall and the floor pin down cx, cy: the image is the pinhole's, not off
    by the half pixel the tiny renderer's corner sampling would give without correction."""
    raw = {"format": "hsgnav-scene/1", "id": "oblique", "wall_height_m": 2.5,
           "rooms": [{"id": "r", "type": "x", "polygon": [[-1, -6], [8, -6], [8, 6], [-1, 6]]}],
           "walls": [{"a": [0.5, 2.5], "b": [5.5, -2.5], "thickness_m": 0.1}], "objects": []}

    cam = CameraProfile(width_px=320, height_px=240)
    fx, fy, cx, cy = cam.intrinsics()
    with SimWorld(parse_scene(raw), cam) as w:
        z = w.render(0.0, 0.0, 0.0).depth_m.astype(np.float64)
    plane = 3.0 - 0.05 * math.sqrt(2)  # the wall's near face: x + y = plane
    us = np.arange(40, 220)
    depth = z[100, us]  # the wall: depth * (1 - (u - cx) / fx) = plane
    assert np.all(depth > 0)
    assert np.median(us - fx * (1 - plane / depth)) == pytest.approx(cx, abs=0.1)
    vs = np.arange(190, 240)
    depth = z[vs, 310]  # the floor: depth * (v - cy) / fy = camera height
    assert np.all(depth > 0)
    assert np.median(vs - cam.height_m * fy / depth) == pytest.approx(cy, abs=0.1)


# -- instances and colour -------------------------------------------------------------------


def test_sofa_seen_blue_and_at_its_depth(world, scene):
    frame = world.render(1.5, 1.5, math.pi / 2)  # facing +y (yaw counter-clockwise)
    sofa = frame.instance_id == SOFA
    assert world.object_id_of(SOFA) == "o0" and world.object_index_to_id[0] == "o0"
    assert sofa.sum() > 20_000
    r, g, b = frame.rgb[sofa].astype(float).mean(axis=0)
    assert b > 1.5 * r and b > 1.5 * g
    # The sofa spans x 1..3 and the camera, at x = 1.5, looks along +y with +x on its
    # right: most of the sofa is in the right half of the image.
    assert np.nonzero(sofa)[1].mean() > world.camera.intrinsics()[2]
    # Depth and mask agree: the nearest sofa pixels are its front face y = 3.0, 1.5 m
    # ahead; none is deeper than its back (y = 3.9) or as deep as the wall behind (2.45).
    depth = frame.depth_m[sofa]
    assert depth.min() == pytest.approx(1.5, abs=0.02)
    assert np.mean(np.abs(depth - 1.5) < 0.02) > 0.3
    assert depth.max() < 2.41
    points = in_object_frame(backproject(frame, world.camera, sofa), scene.objects[0])
    assert np.all(np.abs(points) <= np.asarray(scene.objects[0].size) / 2 + 0.01)


def test_bed_through_the_doorway(world):
    frame = world.render(4.0, 2.0, 0.0)
    bed = frame.instance_id == BED
    assert bed.sum() > 1_000
    # Bed yawed 90 deg: its 1.6 m side faces the door, front face at x = 7.8 - 0.8 = 7.0.
    assert frame.depth_m[bed].min() == pytest.approx(3.0, abs=0.02)
    assert np.all(frame.rgb[bed].mean(axis=0) > 150)  # a white bed stays white-ish
    assert set(np.unique(frame.instance_id)) <= {0, BED}


def test_round_parts_fill_their_boxes(world, scene):
    """The plant's pot (cylinder) and foliage (0.4 x 0.4 x 0.6 ellipsoid) stay in its box."""
    plant = scene.objects[1]
    frame = world.render(2.4, 1.4, math.atan2(0.4 - 1.4, 0.4 - 2.4))
    mask = frame.instance_id == PLANT
    points = in_object_frame(backproject(frame, world.camera, mask), plant)
    half = np.asarray(plant.size) / 2
    assert np.all(np.abs(points) <= half + 0.01)
    # The ellipsoid is taller than wide: its points reach up to the box top.
    assert points[:, 2].max() > half[2] - 0.05
    pot_rgb = frame.rgb[mask][points[:, 2] < -0.2].mean(axis=0)
    leaf_rgb = frame.rgb[mask][points[:, 2] > 0.0].mean(axis=0)
    assert pot_rgb[0] > pot_rgb[2] and leaf_rgb[1] > leaf_rgb[0] and leaf_rgb[1] > leaf_rgb[2]


def test_dense_scene_masks_match_geometry():
    """On a generated house (yawed multi-part objects) every masked pixel lies in its box."""
    dense = _bench_module().make_dense_scene(seed=1)
    cam = CameraProfile(width_px=320, height_px=240)
    with SimWorld(dense, cam) as w:
        seen: set[int] = set()
        for yaw in (0.3, 2.4, 4.5):
            frame = w.render(7.5, 6.0, yaw)  # the middle room's centre, kept free
            ids = np.unique(frame.instance_id)
            assert ids.min() >= 0 and ids.max() <= len(dense.objects)
            for iid in ids[ids > 0]:
                obj = dense.objects[iid - 1]
                pts = in_object_frame(backproject(frame, cam, frame.instance_id == iid), obj)
                assert np.all(np.abs(pts) <= np.asarray(obj.size) / 2 + 0.02), obj.id
                seen.add(int(iid))
        assert len(seen) >= 5


# -- worlds -----------------------------------------------------------------------------


def test_worlds_are_deterministic_and_isolated(scene):
    other = load_scene(TWO_ROOMS)
    a = SimWorld(scene)
    b = SimWorld(other, settings=RenderSettings(with_ceiling=True))
    c = SimWorld(scene)
    try:
        pose = (2.0, 2.0, 0.7)
        fa, _, fc = a.render(*pose), b.render(*pose), c.render(*pose)
        assert np.array_equal(fa.rgb, fc.rgb)
        assert np.array_equal(fa.depth_m, fc.depth_m)
        assert np.array_equal(fa.instance_id, fc.instance_id)
        assert np.array_equal(a.render(*pose).rgb, fa.rgb)  # and again, same world
        assert a.client_id != b.client_id != c.client_id
    finally:
        for w in (a, b, c):
            w.close()
    assert a.closed and b.closed
    a.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        a.render(*pose)


def test_ceiling_option_gives_ceiling_depth(scene):
    pose = (0.5, 2.0, 0.0)  # looking down the living room: the top rows pass over walls
    top = np.zeros((480, 640), dtype=bool)
    top[:20, 220:420] = True
    with SimWorld(scene, settings=RenderSettings(with_ceiling=True)) as w:
        frame = w.render(*pose)
        points = backproject(frame, w.camera, top)
        assert len(points) == top.sum() and np.allclose(points[:, 2], 2.5, atol=0.01)
        assert not np.any(frame.instance_id[top])
    with SimWorld(scene) as w:  # default: no ceiling, nothing to read above the walls
        assert np.all(w.render(*pose).depth_m[top] == 0.0)


def test_cast_rays_report_instances(world):
    ids, fractions = world.cast_rays(np.array([[1.5, 1.5, 0.3], [1.5, 1.5, 1.5]]),
                                     np.array([[1.5, 3.9, 0.3], [1.5, 3.9, 1.5]]))
    assert ids.tolist() == [SOFA, -1]  # low ray hits the sofa front; high one passes over
    assert fractions[0] == pytest.approx((3.0 - 1.5) / 2.4, abs=0.01)
    ids, _ = world.cast_rays(np.array([[1.5, 1.5, 1.5]]), np.array([[1.5, 4.5, 1.5]]))
    assert ids.tolist() == [0]  # the wall: structure


def _bench_module():
    spec = importlib.util.spec_from_file_location(
        "bench_render", ROOT / "benchmarks" / "bench_render.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _egl_world(scene):
    try:
        return SimWorld(scene, CameraProfile(160, 120), RenderSettings(renderer="egl"))
    except RuntimeError as exc:  # no EGL on this machine: the CPU renderer is the default
        pytest.skip(f"EGL renderer unavailable: {exc}")


def test_egl_frames_match_the_cpu_renderer_and_repeat_exactly():
    scene = load_scene(TWO_ROOMS)
    world = _egl_world(scene)
    try:
        first = world.render(1.5, 1.5, 0.3)
        again = world.render(1.5, 1.5, 0.3)
    finally:
        world.close()
    with SimWorld(scene, CameraProfile(160, 120)) as cpu:
        ref = cpu.render(1.5, 1.5, 0.3)
    assert np.array_equal(first.depth_m, again.depth_m)
    assert np.array_equal(first.instance_id, again.instance_id)
    assert (first.instance_id == ref.instance_id).mean() > 0.995
    both = (first.depth_m > 0) & (ref.depth_m > 0)
    assert np.abs(first.depth_m[both] - ref.depth_m[both]).max() < 0.02


def test_loading_the_sim_prints_no_pybullet_banner():
    """issue 27: every process that loaded pybullet printed "pybullet build time ..."."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import services.sim.world"],
                         capture_output=True, text=True, timeout=60,
                         cwd=Path(__file__).resolve().parents[1])
    assert out.returncode == 0 and out.stdout == "" and "pybullet" not in out.stderr
