"""Typed wire messages of contract ``@v1``.

Rules (see docs/ARCHITECTURE.md):
- one class per message; names carry units and frames (``yaw_rad``, ``depth_m``);
- within ``@v1`` changes are additive only: new fields get defaults, no field is removed or
  retyped. Unknown fields are ignored at decode so that newer senders work with older
  receivers; missing or mistyped fields are a :class:`~hsgnav.contracts.ContractError`
  naming the field;
- arrays are :class:`~hsgnav.contracts.arrays.NDArray` (bytes + dtype + shape).
"""

from __future__ import annotations

from enum import StrEnum

import msgspec

from hsgnav.contracts.arrays import NDArray


class Message(msgspec.Struct, kw_only=True, frozen=True):
    """Base of every wire message. ``validate`` checks what types alone cannot."""

    def validate(self) -> None:  # noqa: B027 - optional hook, most messages need none
        """Raise ``ValueError`` naming the field when a value is out of its domain."""


# --- errors and service info -------------------------------------------------------------


class ErrorCode(StrEnum):
    """Why a request failed; every RPC ends in a reply or one of these."""

    BAD_REQUEST = "bad_request"      # undecodable or invalid request payload
    TOO_LARGE = "too_large"          # payload above the channel's size limit
    NOT_FOUND = "not_found"          # unknown episode, scene or object
    CONFLICT = "conflict"            # e.g. a step for another step number or episode
    UNAVAILABLE = "unavailable"      # the service cannot answer now (starting, no episode)
    TIMEOUT = "timeout"              # no reply within the caller's deadline
    INTERNAL = "internal"            # a bug on the serving side; logged there
    OVERLOADED = "overloaded"        # request queue full: retry later or fall back
    BACKEND_UNAVAILABLE = "backend_unavailable"  # model server down / circuit open
    INVALID_ANSWER = "invalid_answer"  # the model's answer failed validation (after repair)


class ErrorReply(Message):
    code: ErrorCode
    message: str
    field: str | None = None
    key: str = ""


class InfoRequest(Message):
    pass


class ServiceInfo(Message):
    name: str
    version: str
    contract_major: int
    config_digest: str
    started_at_ns: int
    pid: int
    robot: str
    counters: dict[str, int] = {}


class Heartbeat(Message):
    """Published by every service once a second from a thread of its own (issue 26): a
    service whose beats stop (dead, SIGSTOPped, wedged) is noticed by the runner within
    seconds, while one busy in a long computation keeps beating and says how long its
    event loop has not run (``loop_lag_ms``)."""

    service: str
    pid: int
    seq: int                  # 0, 1, 2 ... since the service started
    handled: int              # inputs received so far (its ``*.received`` counters): progress
    loop_lag_ms: float        # how long ago its event loop last ran a tick


# --- geometry ------------------------------------------------------------------------------


class Pose(Message):
    """Agent pose in the world frame (metres, z up); the camera is at ``camera_height_m``."""

    x_m: float
    y_m: float
    yaw_rad: float


class CameraInfo(Message):
    width_px: int
    height_px: int
    hfov_deg: float
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    camera_height_m: float
    min_depth_m: float
    max_depth_m: float


# --- episodes ------------------------------------------------------------------------------


class Action(StrEnum):
    STOP = "stop"
    MOVE_FORWARD = "move_forward"
    TURN_LEFT = "turn_left"
    TURN_RIGHT = "turn_right"


class EpisodeSpec(Message):
    """One episode of an ``hsgnav-episodes/1`` file, as the runner sends it to the sim."""

    episode_id: str
    scene_id: str
    task: str
    start_position: tuple[float, float]
    start_yaw_rad: float
    object_category: str
    goal_object_ids: list[str]
    instance_text: str | None = None

    def validate(self) -> None:
        if self.task not in ("objectnav", "textnav"):
            raise ValueError(f"task: must be objectnav|textnav, got '{self.task}'")
        if not self.goal_object_ids:
            raise ValueError("goal_object_ids: needs at least one goal object")


class ResetRequest(Message):
    episode: EpisodeSpec
    max_steps: int = 500

    def validate(self) -> None:
        try:
            self.episode.validate()
        except ValueError as exc:
            raise ValueError(f"episode.{exc}") from None
        if self.max_steps < 1:
            raise ValueError(f"max_steps: must be >= 1, got {self.max_steps}")


class EpisodeInfo(Message):
    """What an agent may know about the episode: the task, never its ground truth."""

    episode_uid: str
    episode_id: str
    scene_id: str
    task: str
    object_category: str
    instance_text: str | None
    max_steps: int
    camera: CameraInfo
    agent_radius_m: float
    agent_height_m: float
    forward_step_m: float
    turn_angle_deg: float


class ResetReply(Message):
    info: EpisodeInfo
    pose: Pose


class StepRequest(Message):
    """Apply ``action`` at step ``step`` of episode ``episode_uid`` (idempotent by step)."""

    episode_uid: str
    step: int
    action: Action


class StepReply(Message):
    episode_uid: str
    step: int            # the step the episode is at after the action (observation index)
    pose: Pose
    collided: bool
    done: bool
    replayed: bool = False   # True when the request repeated an already-applied step
    # real time (``realtime_hz`` > 0): True when the action was taken for the next tick
    # (``step``, ``pose``: the episode now, before it); False for one that came too late
    queued: bool = False


class Observation(Message):
    """Posed RGB-D + instance segmentation at step ``step`` (published once per step)."""

    episode_uid: str
    step: int
    stamp_ns: int
    pose: Pose
    rgb: NDArray            # uint8 [H, W, 3]
    depth_m: NDArray        # float32 [H, W], metres along the optical axis, 0 = no reading
    instance_id: NDArray    # uint16 [H, W], 0 = no object, k+1 = k-th object of the scene
    collided: bool = False  # the action that led here hit something
    done: bool = False
    camera: CameraInfo | None = None
    # The simulated semantic sensor: true category of each instance id in the frame.
    # Only a detector model may read it (services/mapper/detector.py).
    instance_categories: dict[int, str] = {}

    def validate(self) -> None:
        for name in ("rgb", "depth_m", "instance_id"):
            getattr(self, name).validate(name)
        if self.rgb.dtype != "uint8" or len(self.rgb.shape) != 3 or self.rgb.shape[2] != 3:
            raise ValueError(f"rgb: expected uint8 [H, W, 3], got {self.rgb.dtype} "
                             f"{self.rgb.shape}")
        hw = self.rgb.shape[:2]
        if self.depth_m.dtype != "float32" or self.depth_m.shape != hw:
            raise ValueError(f"depth_m: expected float32 {hw}, got {self.depth_m.dtype} "
                             f"{self.depth_m.shape}")
        if self.instance_id.dtype != "uint16" or self.instance_id.shape != hw:
            raise ValueError(f"instance_id: expected uint16 {hw}, got "
                             f"{self.instance_id.dtype} {self.instance_id.shape}")
        _check_pose(self.pose, "pose")   # the mapper grows its grid to the pose (issue 26)


class EpisodeStatus(Message):
    """Published by the sim when an episode starts and when it ends."""

    episode_uid: str
    episode_id: str
    step: int
    done: bool
    reason: str = ""    # "started" | "stop" | "max_steps"


class EpisodeMetrics(Message):
    """Habitat metrics of one finished episode (see hsgnav.metrics for definitions)."""

    episode_uid: str
    episode_id: str
    scene_id: str
    object_category: str
    success: bool           # stop called within 0.1 m (geodesic) of a view point
    success_0_2m: bool      # the same at 0.2 m
    spl: float
    spl_0_2m: float
    soft_spl: float
    dtg_m: float            # final geodesic distance to the nearest view point
    d0_m: float             # geodesic distance from the start
    path_length_m: float
    steps: int
    collisions: int
    stop_called: bool
    trajectory_xy_m: list[tuple[float, float]] = []   # start, then each new position
    # For the failure analysis (hsgnav.metrics.failure_category); additive, so a message
    # from before them decodes with these defaults, which mean "not recorded".
    target_seen_step: int = -1   # first step whose frame showed a goal object (>= the sim's
    #                              seen_min_pixels_frac, median depth <= seen_max_depth_m);
    #                              -1: never seen (or not recorded)
    min_dtg_m: float = -1.0      # least geodesic distance to the goal over the positions
    #                              visited, the start included; -1: not recorded
    stalled_steps: int = 0       # steps at the end since the agent last got > the sim's
    #                              progress_radius_m from its previous progress anchor
    end_reason: str = ""         # "stop" | "max_steps"; "": not recorded
    max_steps: int = 0           # the episode's step budget; 0: not recorded
    idle_steps: int = 0          # real time: ticks with no action in time (the robot stood)
    # TextNav (issue 25): the final geodesic distance to the nearest view point of another
    # instance of the category, one the description does not name (-1: there is none, or
    # not recorded), and whether the agent stopped at one, as a success would have been
    # had that instance been the goal: the wrong-instance stop
    other_instance_dtg_m: float = -1.0
    wrong_instance: bool = False


class MetricsRequest(Message):
    episode_uid: str


class PlannerSummaryRequest(Message):
    episode_uid: str


class NodeOption(Message):
    """One action of a level of hsg's search at one decision (:class:`GraphDecision`):
    a region or zone of the scene graph, an ``opening`` (unexplored space beyond a
    region's frontiers, issue 23) or the ``rest`` (r_u / z_u); its belief weight as given
    to POUCT (not normalised), the probability that a visit finds the target there (q),
    the travel from the agent and the search inside it (m), POUCT's Q and visit count
    (``q_value`` None: never simulated), and the frontiers a visit would tour."""

    id: str
    kind: str
    weight: float
    find: float
    travel_m: float | None              # None: out of reach from the agent on M_t
    search_m: float
    q_value: float | None
    visits: int
    description: str | None = None      # the scene graph's, for a region or zone
    frontiers: list[int] = []           # the frontiers a visit tours (their ids)


class GraphLevel(Message):
    """One level's problem at a decision: ``region`` or ``zone``, its options and the one
    POUCT chose."""

    level: str
    chosen: str
    options: list[NodeOption]


class GraphDecision(Message):
    """One decision of hsg (``planner.hsg.trace``): the choice (``kind``, ``node``), the
    frontier it set out for and the one greedy-semantic's rule picks from the same
    frontiers, map and priors, and each level's problem. What a reader needs to see where
    the search and greedy part ways, and why (``benchmarks/decision_trace.py``)."""

    step: int
    kind: str
    node: str | None = None
    frontier: int | None = None
    greedy_frontier: int | None = None
    levels: list[GraphLevel] = []
    frontier_xy_m: tuple[float, float] | None = None     # the view points of the two
    greedy_xy_m: tuple[float, float] | None = None


class PlannerSummary(Message):
    """The planner's account of one episode (``planner/@rpc/summary``), stored beside the
    sim's metrics in ``episodes.jsonl``: each step's decision reason, counted
    (``explore``, ``approach``, ``recover``, ``wait``, ...), and what the agent's frontier
    chooser reports (``choices``: decisions by kind, i.e. how often it re-planned;
    ``as_greedy``: hsg's decisions by kind and whether they set out for the frontier
    greedy-semantic's rule picks, ``visit_zone/same``; ``watchdogs``: what the follower's
    watchdogs gave up, ``frontiers_given_up`` and ``spots_given_up``), and how often the
    lockstep waited for a gateway answer due and not yet in (``answer_waits``)."""

    episode_uid: str
    agent: str
    steps: int                          # decisions made
    decisions: dict[str, int] = {}
    choices: dict[str, int] = {}
    as_greedy: dict[str, int] = {}
    watchdogs: dict[str, int] = {}
    # the agent's own time per decision (``act``, ms; the waits for graphs, priors and
    # frame scores not included): median and 90th percentile, and the slowest decision (a
    # re-plan: in real time at 2 Hz one over 500 ms costs the robot a tick); -1: not recorded
    act_ms_p50: float = -1.0
    act_ms_p90: float = -1.0
    act_ms_max: float = -1.0
    # issue 24: how many answers the planner waited for at the step they were due, by kind
    # (``priors``, ``frame_scores``); with ``answer_latency_steps`` = 0 nothing is counted
    answer_waits: dict[str, int] = {}
    # TextInstanceNav (issue 25): the verifications (``verified``, ``rejected``,
    # ``verify_failed``) and the steps held for them (``holds``)
    instance: dict[str, int] = {}
    # hsg's decisions one by one, with ``planner.hsg.trace`` (empty otherwise)
    trace: list[GraphDecision] = []


class PlannerDecision(Message):
    """Published by the planner once per decided step (``planner/decision``, issue 27): the
    action it answered the step with, why (the agent's reason: ``spin``, ``explore``,
    ``look``, ``approach``, ``stop_at_target``, ``recover``, ``oracle`` ...) and the point
    it heads for where it has one (the view point of the frontier it explores, the target
    instance it approaches). For a reader that shows the episode as it runs (the runner's
    episode video); nothing steers by it."""

    episode_uid: str
    step: int
    action: Action
    reason: str
    target_xy_m: tuple[float, float] | None = None

    def validate(self) -> None:
        if self.target_xy_m is not None:
            _check_xy(self.target_xy_m, "target_xy_m")


class EpisodeInfoRequest(Message):
    episode_uid: str


class GroundTruthRequest(Message):
    """Labelled oracle access: only oracle baselines may call it."""

    episode_uid: str


class GroundTruthReply(Message):
    episode_uid: str
    goal_object_ids: list[str]
    origin_xy_m: tuple[float, float]
    cell_m: float
    distance_to_goal_m: NDArray   # float32 [rows, cols] geodesic field, inf = unreachable
    navigable: NDArray            # bool [rows, cols]


# --- mapper --------------------------------------------------------------------------------


WORLD_LIMIT_M = 1.0e4        # |x|, |y| of any pose or origin (a house is not 10 km wide)
MIN_CELL_M, MAX_CELL_M = 0.01, 1.0
MAX_GRID_CELLS = 8_000        # a side of an occupancy grid (400 m at 5 cm)
# all its cells (200 m x 200 m at 5 cm; a house is 10-40 m a side): a fuzzed 8192 x 8192
# grid had hsg partition 67 M cells (issue 26's fuzz, docs/journal/2026-12-24-s20-fuzz-restarts.md)
MAX_GRID_AREA = 16_000_000
MAX_INFLATED_BYTES = 512 * 2**20


def _check_xy(xy, field: str) -> None:
    import math

    if not all(math.isfinite(v) and abs(v) <= WORLD_LIMIT_M for v in xy):
        raise ValueError(f"{field}: expected finite coordinates within ±{WORLD_LIMIT_M:g} m, "
                         f"got {tuple(xy)}")


def _check_pose(pose: Pose, field: str) -> None:
    import math

    _check_xy((pose.x_m, pose.y_m), field)
    if not math.isfinite(pose.yaw_rad):
        raise ValueError(f"{field}.yaw_rad: must be finite, got {pose.yaw_rad}")


class CompressedArray(Message):
    """An array compressed with zlib: ``dtype`` + ``shape`` + ``data``. It inflates to
    exactly what ``dtype`` and ``shape`` say, at most :data:`MAX_INFLATED_BYTES`; more is
    refused before it is inflated (a zlib bomb)."""

    dtype: str
    shape: list[int]
    codec: str
    data: bytes

    @classmethod
    def from_numpy(cls, array, level: int = 1) -> CompressedArray:
        import zlib

        wire = NDArray.from_numpy(array)
        return cls(dtype=wire.dtype, shape=wire.shape, codec="zlib",
                   data=zlib.compress(wire.data, level))

    def to_numpy(self):
        import zlib

        if self.codec != "zlib":
            raise ValueError(f"codec: only 'zlib' is supported, got '{self.codec}'")
        expected = self.inflated_bytes()
        inflater = zlib.decompressobj()
        try:
            raw = inflater.decompress(self.data, expected + 1)
        except zlib.error as exc:
            raise ValueError(f"data: not zlib: {exc}") from None
        if len(raw) > expected or inflater.unconsumed_tail:
            raise ValueError(f"data: inflates past the {expected} bytes of dtype "
                             f"{self.dtype} and shape {self.shape}")
        return NDArray(dtype=self.dtype, shape=self.shape, data=raw).to_numpy()

    def inflated_bytes(self) -> int:
        """What the data must inflate to; ValueError naming the field for a dtype or shape
        that is no array's, or one past :data:`MAX_INFLATED_BYTES`."""
        import numpy as np

        try:
            itemsize = np.dtype(self.dtype).itemsize
        except TypeError:
            raise ValueError(f"dtype: not a dtype: {self.dtype!r}") from None
        if any((not isinstance(n, int)) or n < 0 for n in self.shape):
            raise ValueError(f"shape: expected non-negative ints, got {self.shape}")
        size = itemsize * int(np.prod(self.shape, dtype=np.float64))
        if size > MAX_INFLATED_BYTES:
            raise ValueError(f"shape: {self.shape} of {self.dtype} is {size} bytes, more than "
                             f"{MAX_INFLATED_BYTES}")
        return size

    def validate(self) -> None:
        if self.codec != "zlib":
            raise ValueError(f"codec: only 'zlib' is supported, got '{self.codec}'")
        self.inflated_bytes()


class Frontier(Message):
    id: int
    centroid_xy_m: tuple[float, float]
    viewpoint_xy_m: tuple[float, float] | None
    size_cells: int
    info_gain_cells: int      # IG(f): unknown cells visible from the viewpoint (Sec. 5.1)


class ObjectInstance(Message):
    """One 3-D object instance of O_t with its fused label (ApexNav-style accumulation)."""

    id: int
    label: str                       # the stable label: argmax of label_scores
    label_confidence: float          # its share of the accumulated score
    label_scores: dict[str, float]
    n_observations: int
    first_seen_step: int
    last_seen_step: int
    centroid_xyz_m: tuple[float, float, float]
    bbox_min_xyz_m: tuple[float, float, float]
    bbox_max_xyz_m: tuple[float, float, float]
    footprint_xy_m: list[tuple[float, float]]
    color_rgb: tuple[float, float, float]
    color_name: str
    keyframe_ids: list[int] = []


class FrameDetection(Message):
    """Something a detector labelled in a frame, with its confidence in [0, 1]."""

    label: str
    score: float


class MapUpdate(Message):
    """The mapper's state after integrating observation ``step`` of an episode.

    ``occupancy`` is the whole grid (0 unknown, 1 free, 2 occupied), zlib-compressed;
    ``objects`` holds the instances that changed at this step (upserts) and
    ``removed_object_ids`` those merged away, so a receiver rebuilds O_t incrementally
    (``full_objects`` marks an update that lists every instance, e.g. step 0).
    """

    episode_uid: str
    step: int
    stamp_ns: int
    pose: Pose
    done: bool
    origin_xy_m: tuple[float, float]
    cell_m: float
    occupancy: CompressedArray
    frontiers: list[Frontier]
    objects: list[ObjectInstance]
    removed_object_ids: list[int] = []
    full_objects: bool = False
    explored_area_m2: float = 0.0
    keyframe_id: int | None = None
    processing_ms: float = 0.0
    collided: bool = False            # the sim's flag for the action that led to this step
    # what the detector labelled in this step's frame (for the gateway's frame_score)
    frame_detections: list[FrameDetection] = []

    def validate(self) -> None:
        """Ranges before anything is allocated from them (issue 26: ``cell_m`` 1e-9 or a
        0 x 0 grid killed hsg)."""
        _check_pose(self.pose, "pose")
        if not (MIN_CELL_M <= self.cell_m <= MAX_CELL_M):
            raise ValueError(f"cell_m: must be in [{MIN_CELL_M}, {MAX_CELL_M}] m, "
                             f"got {self.cell_m}")
        _check_xy(self.origin_xy_m, "origin_xy_m")
        shape = self.occupancy.shape
        if len(shape) != 2 or not all(1 <= n <= MAX_GRID_CELLS for n in shape) \
                or shape[0] * shape[1] > MAX_GRID_AREA:
            raise ValueError(f"occupancy: expected a 2-D grid of 1 to {MAX_GRID_CELLS} cells "
                             f"a side and at most {MAX_GRID_AREA} in all, got shape {shape}")
        self.occupancy.validate()


class KeyframeRequest(Message):
    episode_uid: str
    keyframe_id: int


class Keyframe(Message):
    keyframe_id: int
    step: int
    pose: Pose
    rgb_jpeg: bytes
    object_ids: list[int] = []


# --- vlm_gateway -----------------------------------------------------------------------------
#
# Every request carries ``deadline_ms``, a budget relative to its arrival at the gateway
# (clocks of different hosts need not agree). The gateway answers within it: a reply or a
# typed error (timeout, overloaded, backend_unavailable, invalid_answer) so that callers fall
# back. Every reply carries :class:`AnswerMeta`.

DEFAULT_DEADLINE_MS = 10_000


class AnswerMeta(Message):
    backend: str              # "offline", "openai", "minilm"
    model: str                # the model behind it ("commonsense-v1", "qwen3-vl:8b", ...)
    latency_ms: float         # time spent at the gateway, queueing included
    cached: bool              # served from the answer cache (all of it, for embed)


class ObjectBrief(Message):
    """An object as a caller knows it: the mapper's stable label and attributes."""

    label: str
    color_name: str = ""
    confidence: float = 1.0
    centroid_xy_m: tuple[float, float] | None = None
    # its measured extent (bounding box, x y z in m) and height of its base above the floor;
    # None: not measured
    size_xyz_m: tuple[float, float, float] | None = None
    base_z_m: float | None = None
    color_rgb: tuple[float, float, float] | None = None   # its measured colour, 0..1


# --- TextInstanceNav (issue 25) ----------------------------------------------------------

GOAL_ATTRIBUTES = ("color", "size", "material", "shape")
GOAL_RELATIONS = ("near", "on", "under", "left_of", "right_of", "beside_door")


class GoalRelation(Message):
    """One relation of the goal instance: ``kind`` of an object of ``category``
    (``beside_door``: of a doorway, ``category`` empty). ``left_of`` / ``right_of`` are as
    seen from the doorway of the goal's room."""

    kind: str
    category: str = ""

    def validate(self) -> None:
        if self.kind not in GOAL_RELATIONS:
            raise ValueError(f"kind: must be one of {', '.join(GOAL_RELATIONS)}, "
                             f"got '{self.kind}'")
        if self.kind != "beside_door" and not self.category.strip():
            raise ValueError(f"category: a '{self.kind}' relation needs the other object's "
                             "category")


class Goal(Message):
    """What an instance text asks for, parsed: the category, its attributes (keys of
    :data:`GOAL_ATTRIBUTES`: "color": "blue" or, with a shade, "light green"; "size":
    "small"), its relations to other
    objects, and the room it is said to be in ("" when the text names none)."""

    category: str
    attributes: dict[str, str] = {}
    relations: list[GoalRelation] = []
    room: str = ""
    text: str = ""                   # the text it was parsed from

    def validate(self) -> None:
        if not self.category.strip():
            raise ValueError("category: a goal needs a category")
        for key in self.attributes:
            if key not in GOAL_ATTRIBUTES:
                raise ValueError(f"attributes: unknown attribute '{key}' "
                                 f"(known: {', '.join(GOAL_ATTRIBUTES)})")
        for i, relation in enumerate(self.relations):
            try:
                relation.validate()
            except ValueError as exc:
                raise ValueError(f"relations[{i}].{exc}") from None


class ParseGoalRequest(Message):
    """Parse an instance text into a :class:`Goal`; ``category`` is the episode's
    object category when the caller knows it (the parse keeps it)."""

    text: str
    category: str = ""
    deadline_ms: int = DEFAULT_DEADLINE_MS

    def validate(self) -> None:
        if not self.text.strip():
            raise ValueError("text: empty instance text")
        _check_deadline(self.deadline_ms)


class ParseGoalReply(Message):
    goal: Goal
    meta: AnswerMeta


class CaptionRequest(Message):
    """Describe a zone: a keyframe (JPEG) and/or the objects it holds."""

    image_jpeg: bytes = b""
    objects: list[ObjectBrief] = []
    context: str = ""
    max_words: int = 40
    deadline_ms: int = DEFAULT_DEADLINE_MS

    def validate(self) -> None:
        if not self.image_jpeg and not self.objects and not self.context:
            raise ValueError("image_jpeg: a caption needs an image, objects or context")
        if self.max_words < 1:
            raise ValueError("max_words: must be at least 1")
        _check_deadline(self.deadline_ms)


class CaptionReply(Message):
    text: str
    meta: AnswerMeta


class SummarizeRequest(Message):
    """Summarise a region from the descriptions of its zones."""

    texts: list[str]
    context: str = ""
    max_words: int = 40
    deadline_ms: int = DEFAULT_DEADLINE_MS

    def validate(self) -> None:
        if not self.texts:
            raise ValueError("texts: at least one text to summarise")
        if self.max_words < 1:
            raise ValueError("max_words: must be at least 1")
        _check_deadline(self.deadline_ms)


class SummarizeReply(Message):
    text: str
    meta: AnswerMeta


class PriorCandidate(Message):
    id: str
    description: str


class PriorRequest(Message):
    """How plausible is it that ``target`` lies in each candidate node (Sec. 5.1)?"""

    target: str
    candidates: list[PriorCandidate]
    deadline_ms: int = DEFAULT_DEADLINE_MS

    def validate(self) -> None:
        if not self.target.strip():
            raise ValueError("target: empty target description")
        ids = [c.id for c in self.candidates]
        if len(set(ids)) != len(ids):
            raise ValueError("candidates: candidate ids must be unique")
        _check_deadline(self.deadline_ms)


class PriorScore(Message):
    id: str
    score: float              # in [0, 1]
    reason: str = ""


class PriorReply(Message):
    scores: list[PriorScore]  # one per candidate, in request order
    meta: AnswerMeta


class VerifyRequest(Message):
    """Is the described object (seen in ``image_jpeg``) the instance ``target`` names?

    TextInstanceNav (issue 25) adds what the agent observed: the parsed ``goal``, the
    ``candidate`` (its label, measured colour and extent), its ``neighbours`` in the object
    graph, the ``room`` it is in (its region's description) and the ``viewpoint_xy_m`` it
    is seen from; a backend without vision answers from these."""

    target: str
    description: str
    image_jpeg: bytes = b""
    deadline_ms: int = DEFAULT_DEADLINE_MS
    goal: Goal | None = None
    candidate: ObjectBrief | None = None
    neighbours: list[ObjectBrief] = []
    room: str = ""
    viewpoint_xy_m: tuple[float, float] | None = None

    def validate(self) -> None:
        if not self.target.strip():
            raise ValueError("target: empty target description")
        if not self.description.strip() and not self.image_jpeg:
            raise ValueError("description: needs a description or an image")
        if self.goal is not None:
            try:
                self.goal.validate()
            except ValueError as exc:
                raise ValueError(f"goal.{exc}") from None
        _check_deadline(self.deadline_ms)


class VerifyReply(Message):
    match: bool
    confidence: float         # in [0, 1]
    reason: str
    meta: AnswerMeta


class EmbedRequest(Message):
    texts: list[str]
    deadline_ms: int = DEFAULT_DEADLINE_MS

    def validate(self) -> None:
        if not self.texts:
            raise ValueError("texts: at least one text to embed")
        _check_deadline(self.deadline_ms)


class EmbedReply(Message):
    vectors: NDArray          # float32 (len(texts), dim), L2-normalised rows
    meta: AnswerMeta


FRAME_PROMPT = "Seems like there is a {target} ahead."   # VLFM's prompt; "" asks for it


class FrameScoreRequest(Message):
    """How well does this frame match ``prompt`` about ``target`` (VLFM's per-frame value)?

    ``detections`` are what the mapper detected in the frame (never ground truth);
    ``image_jpeg`` is the frame itself when the caller has it (e.g. a keyframe). An empty
    ``prompt`` is :data:`FRAME_PROMPT` with the target filled in.
    """

    target: str               # an object category or an instance description
    prompt: str = ""
    detections: list[FrameDetection] = []
    image_jpeg: bytes = b""
    deadline_ms: int = DEFAULT_DEADLINE_MS

    def validate(self) -> None:
        if not self.target.strip():
            raise ValueError("target: empty target description")
        for i, d in enumerate(self.detections):
            if not d.label.strip():
                raise ValueError(f"detections[{i}].label: empty label")
            if not 0.0 <= d.score <= 1.0:          # False for NaN too
                raise ValueError(f"detections[{i}].score: {d.score} not in [0, 1]")
        _check_deadline(self.deadline_ms)

    def prompt_text(self) -> str:
        """The prompt to score the frame against: ``prompt``, else :data:`FRAME_PROMPT`."""
        return self.prompt or FRAME_PROMPT.format(target=self.target.strip())


class FrameScoreReply(Message):
    score: float              # in [0, 1]
    reason: str
    meta: AnswerMeta


class GatewayStatsRequest(Message):
    pass


class ProcedureStats(Message):
    requests: int
    answered: int
    cache_hits: int
    errors: dict[str, int]    # by ErrorCode value
    latency_p50_ms: float
    latency_p90_ms: float
    latency_p99_ms: float


class GatewayStats(Message):
    queue_depth: int          # requests waiting for a backend slot
    in_flight: int            # requests being answered by a backend
    max_queue: int
    cache_hit_rate: float     # over all procedures since start
    cache_entries: int
    procedures: dict[str, ProcedureStats]
    backends: dict[str, str]  # backend -> "closed" | "open" | "half_open" (circuit breaker)
    routes: dict[str, str]    # procedure -> backend


def _check_deadline(deadline_ms: int) -> None:
    if deadline_ms <= 0:
        raise ValueError("deadline_ms: must be positive")


# --- hsg -------------------------------------------------------------------------------------


class GraphNode(Message):
    """A node of HSG_t (paper Sec. 4.1). Ids: ``o{object id}``, ``z{n}``, ``r{n}``; zone and
    region ids are kept across updates by membership overlap."""

    id: str
    layer: str                                  # object | zone | region
    centroid_xy_m: tuple[float, float]
    anchor_xy_m: tuple[float, float] | None     # a free point inside the node's extent
    area_m2: float                              # its Voronoi extent
    children: list[str]                         # ids one layer down
    object_ids: list[int]                       # the mapper's object ids it contains
    parent: str | None = None
    description: str = ""
    description_source: str = "composed"        # label | composed | the gateway backend
    first_step: int = 0
    changed_step: int = 0                       # last step its membership changed

    def validate(self) -> None:
        if self.layer not in ("object", "zone", "region"):
            raise ValueError(f"layer: must be object, zone or region, got '{self.layer}'")


class GraphEdge(Message):
    a: str
    b: str
    kind: str                                   # intra (same layer) | inter (child -> parent)
    weight: float = 0.0                         # Eq. 5 affinity for intra edges


class SceneGraph(Message):
    """HSG_t after the map update of ``step``; ``version`` grows with every publication
    (a re-publication with new descriptions keeps the step)."""

    episode_uid: str
    step: int
    version: int
    stamp_ns: int
    nodes: list[GraphNode]
    edges: list[GraphEdge]
    origin_xy_m: tuple[float, float]
    cell_m: float
    zone_raster: CompressedArray                # int32 index into zone_ids per cell, -1 none
    zone_ids: list[str]
    processing_ms: float = 0.0
    pending_descriptions: int = 0               # captions/summaries asked for, not yet back
    # issue 24: the episode's gateway answers hsg waited for at the rebuild they were due
    # (answer_latency_steps > 0), so far; the planner reports it as answer_waits["hsg"]
    answer_waits: int = 0


class SceneGraphRequest(Message):
    episode_uid: str = ""                       # empty: the current episode
