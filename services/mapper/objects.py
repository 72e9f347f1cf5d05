"""The 3-D object instance map O_t (paper Sec. 4.2 and 4.4), built from detections only.

Method, following ConceptGraphs (Gu et al., 2024) for geometry and ApexNav (Zhang et al.,
2025) for semantics:

1. *Lift*: each detection's mask pixels with valid depth (every ``stride_px``-th, or
   sparser for near masks while the samples stay within a third of a voxel) are
   back-projected to the world (:func:`hsgnav.geometry.backproject` on the mask's bounding
   box); points farther than ``depth_gate_m`` from the mask's median depth are dropped
   (a mask edge bleeding onto the wall behind), as are points beyond ``max_depth_m``.
2. *Voxelise* at ``voxel_m``: an observation is a sorted set of int64 voxel keys.
3. *Associate*: ConceptGraphs' geometric similarity is the share of the detection's points
   within a distance of the object's points; here, the share of the detection's voxels
   within one voxel (26-neighbourhood) of the instance's voxels, with candidates first
   filtered by bounding-box overlap. The semantic term is label compatibility: a label the
   instance has been seen with needs ``overlap_threshold``, another label the higher
   ``relabel_overlap_threshold`` (the same physical object, seen under another name). The
   best passing candidate wins; none: a new instance.
4. *Fuse*: union of voxels (capped), ``label_scores[label] += score`` (ApexNav's
   accumulated confidence: the stable label is the argmax), bbox, centroid, colour votes,
   timestamps, keyframe ids.
5. *Post-merge* (ConceptGraphs): every ``merge_every_steps`` (or on :meth:`ObjectMap.merge`),
   instances changed since the last merge are merged with an overlapping instance when the
   share of the smaller one's voxels near the larger one reaches
   ``merge_overlap_threshold`` (compatible labels: one's stable label is among the other's
   labels) or ``merge_relabel_threshold`` (any labels); or, for compatible labels, when it
   reaches ``overlap_threshold`` and the smaller bbox lies ``merge_box_containment``
   inside the larger one (two views of one object, e.g. the two long sides of an island,
   share the top but few voxels).

Honesty: only ``Detection.mask``, ``label`` and ``score`` are read, with depth and pose;
``Detection.gt_instance_id`` never is.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from hsgnav.geometry import PinholeCamera, backproject
from services.mapper.colors import dominant_color
from services.mapper.detector import Detection

Xyz = tuple[float, float, float]

# -- voxel keys -------------------------------------------------------------------------
# key = (ix + 2^20) << 42 | (iy + 2^20) << 21 | (iz + 2^20): 21 bits per axis, so at 5 cm
# a map spans ±52 km; neighbour keys are key + offset (no carries inside that range).
_BITS = 21
_OFFSET = 1 << (_BITS - 1)
_FIELD = (1 << _BITS) - 1
_NEIGHBOURS = np.array([(dx << (2 * _BITS)) + (dy << _BITS) + dz
                        for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)
                        if (dx, dy, dz) != (0, 0, 0)], dtype=np.int64)


def voxel_keys(points_m: np.ndarray, voxel_m: float) -> np.ndarray:
    """Sorted unique int64 keys of the voxels holding ``points_m`` [N, 3]."""
    ijk = np.floor(points_m / voxel_m).astype(np.int64) + _OFFSET
    return np.unique((ijk[:, 0] << (2 * _BITS)) | (ijk[:, 1] << _BITS) | ijk[:, 2])


def voxel_indices(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer voxel coordinates (ix, iy, iz) of int64 keys, one flat array per axis."""
    return (((keys >> (2 * _BITS)) & _FIELD) - _OFFSET, ((keys >> _BITS) & _FIELD) - _OFFSET,
            (keys & _FIELD) - _OFFSET)


def voxel_centres(keys: np.ndarray, voxel_m: float) -> np.ndarray:
    """Voxel centres [N, 3] (float64, metres) of int64 keys."""
    return (np.stack(voxel_indices(keys), axis=1) + 0.5) * voxel_m


def _contains(sorted_ref: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """Bool per query: is it in the sorted key array (np.isin by binary search)?"""
    idx = np.searchsorted(sorted_ref, queries)
    np.minimum(idx, sorted_ref.size - 1, out=idx)
    return sorted_ref[idx] == queries


def near_share(queries: np.ndarray, sorted_ref: np.ndarray) -> float:
    """Share of the query voxels that are in, or a 26-neighbour of, ``sorted_ref``.

    Exact hits are found first; only the misses pay for the 26 neighbour look-ups.
    """
    if queries.size == 0 or sorted_ref.size == 0:
        return 0.0
    hit = _contains(sorted_ref, queries)
    misses = queries[~hit]
    n_near = 0
    if misses.size:
        around = (misses[:, None] + _NEIGHBOURS[None, :]).ravel()
        n_near = int(_contains(sorted_ref, around).reshape(misses.size, -1).any(axis=1).sum())
    return (int(hit.sum()) + n_near) / queries.size


# -- the map ----------------------------------------------------------------------------

@dataclass(frozen=True)
class ObjectMapSettings:
    voxel_m: float = 0.05
    stride_px: int = 2                 # pixel subsampling inside masks (minimum; coarser
    #                                    for near masks, see ObjectMap._stride_px)
    min_points: int = 15               # detections with fewer valid 3-D points are ignored
    overlap_threshold: float = 0.25    # ConceptGraphs-style geometric similarity to associate
    relabel_overlap_threshold: float = 0.5  # ... for a label the instance was never seen with
    max_depth_m: float = 5.0
    depth_gate_m: float = 0.5          # keep points within the mask's median depth ± this
    merge_every_steps: int = 10        # periodic merge of instances that overlap (ConceptGraphs)
    merge_overlap_threshold: float = 0.5   # share of the smaller instance near the larger
    merge_relabel_threshold: float = 0.8   # ... when their labels are not compatible
    merge_box_containment: float = 0.8     # or: compatible, >= overlap_threshold and the
    #                                        smaller bbox this much inside the larger one
    max_voxels: int = 20000            # per instance; beyond, an even subsample is kept
    color_samples: int = 256           # pixels per detection that vote for the colour name
    max_keyframes_per_object: int = 32  # most recent keyframe ids kept per instance


@dataclass
class ObjectInstance:
    """One physical object o_i of O_t. Geometry is the voxel set; the rest derives from it.

    ``label_scores``: accumulated detection scores per label (ApexNav); ``color_votes``:
    accumulated (score x pixel share) per colour name, ``color_sums`` the matching
    weighted RGB sums (``color_rgb`` = the dominant name's mean).
    """

    id: int
    voxels: np.ndarray
    voxel_m: float
    bbox_min_xyz_m: Xyz
    bbox_max_xyz_m: Xyz
    centroid_xyz_m: Xyz
    label_scores: dict[str, float]
    n_observations: int
    first_seen_step: int
    last_seen_step: int
    color_rgb: Xyz = (0.5, 0.5, 0.5)
    color_name: str = "gray"
    keyframe_ids: list[int] = field(default_factory=list)
    color_votes: dict[str, float] = field(default_factory=dict)
    color_sums: dict[str, Xyz] = field(default_factory=dict)

    @property
    def stable_label(self) -> str:
        """The label with the largest accumulated score (ties: alphabetical)."""
        return min(self.label_scores, key=lambda k: (-self.label_scores[k], k))

    @property
    def label_confidence(self) -> float:
        """Share of the stable label in the total accumulated score, in (0, 1]."""
        total = sum(self.label_scores.values())
        return self.label_scores[self.stable_label] / total if total > 0 else 0.0

    @property
    def total_score(self) -> float:
        return float(sum(self.label_scores.values()))

    def footprint_xy_m(self, max_points: int = 32) -> list[tuple[float, float]]:
        """Convex hull (counter-clockwise) of the voxels projected to the floor."""
        centres = voxel_centres(self.voxels, self.voxel_m)[:, :2]
        h = self.voxel_m / 2
        corners = (centres[:, None, :] + np.array([[-h, -h], [h, -h], [h, h], [-h, h]])[None])
        hull = cv2.convexHull(corners.reshape(-1, 2).astype(np.float32)).reshape(-1, 2)
        if len(hull) > max_points:
            hull = hull[np.linspace(0, len(hull), max_points, endpoint=False).astype(int)]
        return [(float(x), float(y)) for x, y in hull]

    def refresh_geometry(self) -> None:
        """Bbox (voxel faces) and centroid (mean voxel centre) from the voxel set."""
        axes, v = voxel_indices(self.voxels), self.voxel_m
        self.bbox_min_xyz_m = _xyz([float(a.min()) * v for a in axes])
        self.bbox_max_xyz_m = _xyz([float(a.max() + 1) * v for a in axes])
        self.centroid_xyz_m = _xyz([(float(a.mean()) + 0.5) * v for a in axes])

    def add_color(self, name: str, rgb: Xyz, weight: float) -> None:
        self.color_votes[name] = self.color_votes.get(name, 0.0) + weight
        old = self.color_sums.get(name, (0.0, 0.0, 0.0))
        self.color_sums[name] = _xyz(np.add(old, np.multiply(rgb, weight)))
        self.color_name = max(self.color_votes, key=lambda k: (self.color_votes[k], k))
        votes = self.color_votes[self.color_name]
        if votes > 0:
            self.color_rgb = _xyz(np.divide(self.color_sums[self.color_name], votes))


@dataclass(frozen=True)
class _Observation:
    """A detection lifted to 3-D: sorted voxel keys and what fusion needs of it."""

    keys: np.ndarray
    lo_m: np.ndarray
    hi_m: np.ndarray
    label: str
    score: float
    color_name: str
    color_rgb: Xyz
    color_share: float


class ObjectMap:
    """O_t: object instances fused from detections, RGB-D and pose (see the module doc).

    After each :meth:`integrate`, ``last_assignment`` holds, per detection, the id of the
    instance it went to (after this step's merges; 0: ignored, too few 3-D points) and
    ``last_merges`` maps each id removed by merging to the id it was merged into (chains
    resolved), for callers that keep references to instances (scene-graph edges).
    """

    def __init__(self, settings: ObjectMapSettings | None = None) -> None:
        self.settings = settings or ObjectMapSettings()
        self.objects: dict[int, ObjectInstance] = {}
        self.last_assignment: list[int] = []
        self.last_merges: dict[int, int] = {}
        self._next_id = 1
        self._next_merge_step: int | None = None
        self._dirty: set[int] = set()
        self._boxes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def integrate(self, detections: list[Detection], depth_m: np.ndarray, rgb: np.ndarray,
                  camera: PinholeCamera, x_m: float, y_m: float, yaw_rad: float, step: int,
                  keyframe_id: int | None = None) -> tuple[set[int], set[int]]:
        """Fuse one frame's detections; returns (ids upserted, ids removed by merging)."""
        upserted: set[int] = set()
        self.last_assignment = []
        for det in detections:
            obs = self._lift(det, depth_m, rgb, camera, x_m, y_m, yaw_rad)
            if obs is None:
                self.last_assignment.append(0)
                continue
            match = self._associate(obs)
            inst = self._create(obs, step) if match is None else self.objects[match]
            if match is not None:
                self._fuse(inst, obs, step)
            self._add_keyframe(inst, keyframe_id)
            upserted.add(inst.id)
            self._dirty.add(inst.id)
            self.last_assignment.append(inst.id)
        self.last_merges = {}
        if self._next_merge_step is None:
            self._next_merge_step = step + self.settings.merge_every_steps
        if step >= self._next_merge_step:
            self._next_merge_step = step + self.settings.merge_every_steps
            self.last_merges = self._merge_overlapping()
            upserted |= set(self.last_merges.values())
        self.last_assignment = [self._resolve(i) for i in self.last_assignment]
        removed = set(self.last_merges)
        return upserted - removed, removed

    def merge(self) -> dict[int, int]:
        """Run the post-merge now (e.g. before a scene-graph update); {removed: kept}."""
        self.last_merges = self._merge_overlapping()
        return self.last_merges

    def _resolve(self, inst_id: int) -> int:
        return self.last_merges.get(inst_id, inst_id)

    # -- lifting ------------------------------------------------------------------------

    def _lift(self, det: Detection, depth_m: np.ndarray, rgb: np.ndarray,
              camera: PinholeCamera, x_m: float, y_m: float, yaw_rad: float
              ) -> _Observation | None:
        s = self.settings
        rows, cols = np.flatnonzero(det.mask.any(axis=1)), np.flatnonzero(det.mask.any(axis=0))
        if rows.size == 0:
            return None
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        depth = np.where(det.mask[r0:r1, c0:c1], depth_m[r0:r1, c0:c1], np.float32(0))
        crop = replace(camera, width_px=int(c1 - c0), height_px=int(r1 - r0),
                       cx_px=camera.cx_px - c0, cy_px=camera.cy_px - r0)
        points, rr, cc = backproject(depth, crop, x_m, y_m, yaw_rad,
                                     self._stride_px(depth, camera.fx_px))
        if len(points) < s.min_points:
            return None
        d = depth[rr, cc]
        median_m = np.partition(d, d.size // 2)[d.size // 2]
        keep = (d <= s.max_depth_m) & (np.abs(d - median_m) <= s.depth_gate_m)
        if int(np.count_nonzero(keep)) < s.min_points:
            return None
        points, rr, cc = points[keep], rr[keep], cc[keep]
        if det.color is not None:  # measured by the detector (the realistic profile)
            name, color, share = det.color
        else:
            step = max(1, len(rr) // s.color_samples)
            name, color, share = dominant_color(rgb[rr[::step] + r0, cc[::step] + c0])
        lo = np.array([points[:, i].min() for i in range(3)])
        hi = np.array([points[:, i].max() for i in range(3)])
        return _Observation(voxel_keys(points, s.voxel_m), lo, hi, det.label,
                            float(det.score), name, color, share)

    def _stride_px(self, masked_depth_m: np.ndarray, fx_px: float) -> int:
        """Pixel stride: ``stride_px``, or coarser while samples stay <= voxel_m / 3 apart
        at the mask's (sparsely sampled) median depth: near masks need far fewer pixels."""
        s = self.settings
        sample = masked_depth_m[::8, ::8]
        sample = sample[sample > 0]
        if sample.size == 0:
            return s.stride_px
        d_m = float(np.partition(sample, sample.size // 2)[sample.size // 2])
        return max(s.stride_px, int(s.voxel_m * fx_px / (3.0 * d_m)))

    # -- association and fusion ---------------------------------------------------------

    def _box_index(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._boxes is None:
            ids = np.fromiter(self.objects, dtype=np.int64, count=len(self.objects))
            lo = np.array([self.objects[i].bbox_min_xyz_m for i in ids]).reshape(-1, 3)
            hi = np.array([self.objects[i].bbox_max_xyz_m for i in ids]).reshape(-1, 3)
            self._boxes = (ids, lo, hi)
        return self._boxes

    def _associate(self, obs: _Observation) -> int | None:
        """The best instance the observation overlaps enough for its label, or None."""
        s = self.settings
        ids, lo, hi = self._box_index()
        if ids.size == 0:
            return None
        margin = s.voxel_m
        near = np.all((obs.lo_m <= hi + margin) & (obs.hi_m >= lo - margin), axis=1)
        best, best_share = None, -1.0
        for inst_id in ids[near]:
            inst = self.objects[int(inst_id)]
            share = near_share(obs.keys, inst.voxels)
            needed = (s.overlap_threshold if obs.label in inst.label_scores
                      else s.relabel_overlap_threshold)
            if share >= needed and share > best_share:
                best, best_share = int(inst_id), share
        return best

    def _create(self, obs: _Observation, step: int) -> ObjectInstance:
        inst = ObjectInstance(
            id=self._next_id, voxels=obs.keys, voxel_m=self.settings.voxel_m,
            bbox_min_xyz_m=(0.0, 0.0, 0.0), bbox_max_xyz_m=(0.0, 0.0, 0.0),
            centroid_xyz_m=(0.0, 0.0, 0.0), label_scores={obs.label: obs.score},
            n_observations=1, first_seen_step=step, last_seen_step=step)
        self._next_id += 1
        inst.refresh_geometry()
        inst.add_color(obs.color_name, obs.color_rgb, obs.score * obs.color_share)
        self.objects[inst.id] = inst
        self._boxes = None
        return inst

    def _fuse(self, inst: ObjectInstance, obs: _Observation, step: int) -> None:
        inst.voxels = self._capped(np.union1d(inst.voxels, obs.keys))
        inst.label_scores[obs.label] = inst.label_scores.get(obs.label, 0.0) + obs.score
        inst.n_observations += 1
        inst.last_seen_step = max(inst.last_seen_step, step)
        inst.add_color(obs.color_name, obs.color_rgb, obs.score * obs.color_share)
        inst.refresh_geometry()
        self._boxes = None

    def _capped(self, keys: np.ndarray) -> np.ndarray:
        """An even subsample of sorted keys beyond ``max_voxels`` (bounded memory)."""
        n, cap = keys.size, self.settings.max_voxels
        return keys if n <= cap else keys[np.linspace(0, n - 1, cap).astype(np.int64)]

    def _add_keyframe(self, inst: ObjectInstance, keyframe_id: int | None) -> None:
        if keyframe_id is None or (inst.keyframe_ids and inst.keyframe_ids[-1] == keyframe_id):
            return
        inst.keyframe_ids.append(keyframe_id)
        del inst.keyframe_ids[:-self.settings.max_keyframes_per_object]

    # -- post-merge ---------------------------------------------------------------------

    def _merge_overlapping(self) -> dict[int, int]:
        """Merge changed instances into overlapping ones; {removed id: kept id}."""
        merges: dict[int, int] = {}
        for a_id in sorted(self._dirty):
            a = self.objects.get(a_id)
            if a is None:
                continue
            for b_id in self._overlapping_boxes(a):
                b = self.objects[b_id]
                small, large = (a, b) if a.voxels.size <= b.voxels.size else (b, a)
                if self._should_merge(small, large):
                    kept, gone = (a, b) if a.id < b.id else (b, a)
                    self._absorb(kept, gone)
                    merges[gone.id] = kept.id
                    if gone is a:
                        break
        # An instance that absorbed another has grown: compare it again at the next pass.
        self._dirty = {kept for kept in merges.values() if kept in self.objects}
        for gone, kept in merges.items():  # resolve chains a -> b -> c
            while kept in merges:
                kept = merges[kept]
            merges[gone] = kept
        return merges

    def _should_merge(self, small: ObjectInstance, large: ObjectInstance) -> bool:
        s = self.settings
        share = near_share(small.voxels, large.voxels)
        compatible = (small.stable_label in large.label_scores
                      or large.stable_label in small.label_scores)
        if not compatible:
            return share >= s.merge_relabel_threshold
        return share >= s.merge_overlap_threshold or (
            share >= s.overlap_threshold
            and _box_containment(small, large) >= s.merge_box_containment)

    def _overlapping_boxes(self, inst: ObjectInstance) -> list[int]:
        ids, lo, hi = self._box_index()
        m = self.settings.voxel_m
        near = np.all((np.asarray(inst.bbox_min_xyz_m) <= hi + m)
                      & (np.asarray(inst.bbox_max_xyz_m) >= lo - m), axis=1)
        return [int(i) for i in ids[near] if int(i) != inst.id and int(i) in self.objects]

    def _absorb(self, kept: ObjectInstance, gone: ObjectInstance) -> None:
        kept.voxels = self._capped(np.union1d(kept.voxels, gone.voxels))
        for label, score in gone.label_scores.items():
            kept.label_scores[label] = kept.label_scores.get(label, 0.0) + score
        for name, votes in gone.color_votes.items():
            if votes > 0:
                kept.add_color(name, _xyz(np.divide(gone.color_sums[name], votes)), votes)
        kept.n_observations += gone.n_observations
        kept.first_seen_step = min(kept.first_seen_step, gone.first_seen_step)
        kept.last_seen_step = max(kept.last_seen_step, gone.last_seen_step)
        kept.keyframe_ids = sorted(set(kept.keyframe_ids) | set(gone.keyframe_ids))[
            -self.settings.max_keyframes_per_object:]
        kept.refresh_geometry()
        del self.objects[gone.id]
        self._boxes = None


def _box_containment(small: ObjectInstance, large: ObjectInstance) -> float:
    """Volume share of ``small``'s bbox inside ``large``'s bbox."""
    lo = np.maximum(small.bbox_min_xyz_m, large.bbox_min_xyz_m)
    hi = np.minimum(small.bbox_max_xyz_m, large.bbox_max_xyz_m)
    inter = float(np.prod(np.clip(hi - lo, 0.0, None)))
    volume = float(np.prod(np.subtract(small.bbox_max_xyz_m, small.bbox_min_xyz_m)))
    return inter / volume if volume > 0 else 0.0


def _xyz(values) -> Xyz:
    return (float(values[0]), float(values[1]), float(values[2]))
