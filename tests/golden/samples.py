"""The messages behind the golden msgpack files (one per wire type).

``python -m tests.golden.samples`` writes a ``*.msgpack`` file for every sample whose
encoding changed; the previous file moves to ``history/{name}.{n}.msgpack`` and must keep
decoding (an additive change within ``@v1``). Do it only for a deliberate change of the
contract and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from hsgnav.contracts import encode
from hsgnav.contracts import messages as m
from hsgnav.contracts.arrays import NDArray

HERE = Path(__file__).parent

POSE = m.Pose(x_m=1.5, y_m=-2.25, yaw_rad=0.5)
CAMERA = m.CameraInfo(width_px=4, height_px=3, hfov_deg=79.0, fx_px=2.4, fy_px=2.4,
                      cx_px=2.0, cy_px=1.5, camera_height_m=0.88, min_depth_m=0.5,
                      max_depth_m=5.0)
SPEC = m.EpisodeSpec(episode_id="e0", scene_id="two_rooms", task="objectnav",
                     start_position=(1.5, 1.5), start_yaw_rad=0.0, object_category="bed",
                     goal_object_ids=["o2"], instance_text=None)
INFO = m.EpisodeInfo(episode_uid="e0.1", episode_id="e0", scene_id="two_rooms",
                     task="objectnav", object_category="bed", instance_text=None,
                     max_steps=500, camera=CAMERA, agent_radius_m=0.18, agent_height_m=0.88,
                     forward_step_m=0.25, turn_angle_deg=30.0)


def _frame_arrays() -> dict[str, NDArray]:
    rgb = np.arange(4 * 3 * 3, dtype=np.uint8).reshape(3, 4, 3)
    depth = np.linspace(0.0, 5.0, 12, dtype=np.float32).reshape(3, 4)
    inst = np.array([[0, 1, 1, 0], [0, 2, 2, 0], [0, 0, 0, 3]], dtype=np.uint16)
    return {"rgb": NDArray.from_numpy(rgb), "depth_m": NDArray.from_numpy(depth),
            "instance_id": NDArray.from_numpy(inst)}


OBJECT = m.ObjectInstance(
    id=3, label="chair", label_confidence=0.8, label_scores={"chair": 2.4, "stool": 0.6},
    n_observations=4, first_seen_step=2, last_seen_step=9, centroid_xyz_m=(1.0, 2.0, 0.45),
    bbox_min_xyz_m=(0.7, 1.7, 0.0), bbox_max_xyz_m=(1.3, 2.3, 0.9),
    footprint_xy_m=[(0.7, 1.7), (1.3, 1.7), (1.3, 2.3)], color_rgb=(0.5, 0.3, 0.1),
    color_name="brown", keyframe_ids=[1, 2])


def _map_update() -> m.MapUpdate:
    grid = np.array([[0, 1, 1], [1, 2, 0]], dtype=np.uint8)
    return m.MapUpdate(
        episode_uid="e0.1", step=9, stamp_ns=5, pose=POSE, done=False, origin_xy_m=(-1.0, -2.0),
        cell_m=0.05, occupancy=m.CompressedArray.from_numpy(grid),
        frontiers=[m.Frontier(id=1, centroid_xy_m=(1.0, 1.0), viewpoint_xy_m=(0.5, 0.5),
                              size_cells=12, info_gain_cells=300),
                   m.Frontier(id=2, centroid_xy_m=(2.0, 1.0), viewpoint_xy_m=None,
                              size_cells=6, info_gain_cells=0)],
        objects=[OBJECT], removed_object_ids=[7], full_objects=False, explored_area_m2=12.5,
        keyframe_id=2, processing_ms=11.5,
        frame_detections=[m.FrameDetection(label="bed", score=0.8)])

NODE = m.GraphNode(id="z0", layer="zone", centroid_xy_m=(1.0, 2.0), anchor_xy_m=(1.1, 2.0),
                   area_m2=6.5, children=["o3", "o4"], object_ids=[3, 4], parent="r0",
                   description="zone with a bed and a nightstand", first_step=0,
                   changed_step=10)
META = m.AnswerMeta(backend="offline", model="commonsense-v1", latency_ms=1.25, cached=False)


_OPTION = m.NodeOption(id="region:2", kind="region", weight=0.25, find=0.5, travel_m=6.5,
                       search_m=3.0, q_value=4.75, visits=120, description="a bathroom",
                       frontiers=[3, 4])
_LEVEL = m.GraphLevel(level="region", chosen="region:2", options=[
    _OPTION, m.NodeOption(id="opening:1", kind="opening", weight=0.5, find=0.7, travel_m=None,
                          search_m=0.0, q_value=None, visits=0, frontiers=[5])])
_DECISION = m.GraphDecision(step=40, kind="visit_region", node="region:2", frontier=3,
                            greedy_frontier=5, levels=[_LEVEL])
_DECISION_XY = msgspec.structs.replace(_DECISION, frontier_xy_m=(1.5, 2.0),
                                       greedy_xy_m=(4.0, -0.5))

SAMPLES: dict[str, m.Message] = {
    "error_reply": m.ErrorReply(code=m.ErrorCode.BAD_REQUEST, message="invalid StepRequest",
                                field="action", key="hsgnav/@v1/r/sim/@rpc/step"),
    "info_request": m.InfoRequest(),
    "service_info": m.ServiceInfo(name="sim", version="0.1.0", contract_major=1,
                                  config_digest="0123456789abcdef", started_at_ns=10**18,
                                  pid=42, robot="robot0", counters={"sim.step.requests": 3}),
    "heartbeat": m.Heartbeat(service="mapper", pid=42, seq=7, handled=120, loop_lag_ms=3.5),
    "planner_decision": m.PlannerDecision(episode_uid="e0.1", step=14,
                                          action=m.Action.MOVE_FORWARD, reason="explore",
                                          target_xy_m=(2.5, -1.25)),
    "pose": POSE,
    "camera_info": CAMERA,
    "episode_spec": SPEC,
    "reset_request": m.ResetRequest(episode=SPEC, max_steps=500),
    "episode_info": INFO,
    "reset_reply": m.ResetReply(info=INFO, pose=POSE),
    "step_request": m.StepRequest(episode_uid="e0.1", step=3, action=m.Action.MOVE_FORWARD),
    "step_reply": m.StepReply(episode_uid="e0.1", step=4, pose=POSE, collided=False,
                              done=False, replayed=False),
    "observation": m.Observation(episode_uid="e0.1", step=4, stamp_ns=123456789, pose=POSE,
                                 collided=True, done=False, camera=CAMERA,
                                 instance_categories={1: "chair", 2: "bed", 3: "plant"},
                                 **_frame_arrays()),
    "episode_info_request": m.EpisodeInfoRequest(episode_uid="e0.1"),
    "compressed_array": m.CompressedArray.from_numpy(np.arange(6, dtype=np.int16)),
    "frontier": m.Frontier(id=1, centroid_xy_m=(1.0, 1.0), viewpoint_xy_m=(0.5, 0.5),
                           size_cells=12, info_gain_cells=300),
    "object_instance": OBJECT,
    "map_update": _map_update(),
    "keyframe_request": m.KeyframeRequest(episode_uid="e0.1", keyframe_id=2),
    "keyframe": m.Keyframe(keyframe_id=2, step=9, pose=POSE, rgb_jpeg=b"\xff\xd8\xff\xd9",
                           object_ids=[3]),
    "episode_status": m.EpisodeStatus(episode_uid="e0.1", episode_id="e0", step=21,
                                      done=True, reason="stop"),
    "episode_metrics": m.EpisodeMetrics(
        episode_uid="e0.1", episode_id="e0", scene_id="two_rooms", object_category="bed",
        success=True, success_0_2m=True, spl=0.95, spl_0_2m=0.95, soft_spl=0.9, dtg_m=0.05,
        d0_m=4.5, path_length_m=4.75, steps=21, collisions=0, stop_called=True,
        trajectory_xy_m=[(1.5, 1.5), (1.75, 1.5)], target_seen_step=3, min_dtg_m=0.05,
        stalled_steps=6, end_reason="stop", max_steps=500, other_instance_dtg_m=2.5),
    "metrics_request": m.MetricsRequest(episode_uid="e0.1"),
    "ground_truth_request": m.GroundTruthRequest(episode_uid="e0.1"),
    "ground_truth_reply": m.GroundTruthReply(
        episode_uid="e0.1", goal_object_ids=["o2"], origin_xy_m=(-0.5, -0.5), cell_m=0.05,
        distance_to_goal_m=NDArray.from_numpy(np.array([[0.0, np.inf]], dtype=np.float32)),
        navigable=NDArray.from_numpy(np.array([[True, False]]))),
    "graph_node": NODE,
    "graph_edge": m.GraphEdge(a="o3", b="z0", kind="inter"),
    "scene_graph": m.SceneGraph(
        episode_uid="e0.1", step=10, version=2, stamp_ns=7, nodes=[NODE],
        edges=[m.GraphEdge(a="o3", b="o4", kind="intra", weight=0.75)], origin_xy_m=(-1.0, -2.0),
        cell_m=0.1, zone_raster=m.CompressedArray.from_numpy(np.array([[0, -1]], np.int32)),
        zone_ids=["z0"], processing_ms=12.5, pending_descriptions=1),
    "scene_graph_request": m.SceneGraphRequest(episode_uid="e0.1"),
    "answer_meta": META,
    "object_brief": m.ObjectBrief(label="tv_monitor", color_name="black",
                                  centroid_xy_m=(0.5, 1.5), size_xyz_m=(1.0, 0.1, 0.6),
                                  base_z_m=0.5),
    "prior_candidate": m.PriorCandidate(id="z3", description="a bedroom with a dresser"),
    "prior_score": m.PriorScore(id="z3", score=0.25, reason="beds are typical of bedrooms"),
    "procedure_stats": m.ProcedureStats(requests=1, answered=1, cache_hits=0, errors={},
                                        latency_p50_ms=2.0, latency_p90_ms=2.0,
                                        latency_p99_ms=2.0),
    "caption_request": m.CaptionRequest(
        image_jpeg=b"\xff\xd8\xff\xd9", context="zone 3",
        objects=[m.ObjectBrief(label="sofa", color_name="blue", confidence=0.9,
                               centroid_xy_m=(1.0, 2.0)), m.ObjectBrief(label="lamp")],
        max_words=30, deadline_ms=2000),
    "caption_reply": m.CaptionReply(text="a living room area with a blue sofa", meta=META),
    "summarize_request": m.SummarizeRequest(texts=["a blue sofa", "a tv on a stand"],
                                            deadline_ms=2000),
    "summarize_reply": m.SummarizeReply(text="a living room", meta=META),
    "prior_request": m.PriorRequest(
        target="toilet", deadline_ms=2000,
        candidates=[m.PriorCandidate(id="r1", description="a bathroom with a sink"),
                    m.PriorCandidate(id="r2", description="a kitchen")]),
    "prior_reply": m.PriorReply(scores=[m.PriorScore(id="r1", score=0.9, reason="bathroom"),
                                        m.PriorScore(id="r2", score=0.05)], meta=META),
    "verify_request": m.VerifyRequest(
        target="the blue sofa", description="a blue sofa", image_jpeg=b"\xff\xd8\xff\xd9",
        deadline_ms=2000, goal=m.Goal(category="sofa", attributes={"color": "blue"}),
        candidate=m.ObjectBrief(label="sofa", color_name="blue", centroid_xy_m=(2.0, 1.0)),
        neighbours=[m.ObjectBrief(label="coffee_table", centroid_xy_m=(2.0, 2.0))],
        room="a living room", viewpoint_xy_m=(1.0, 1.0)),
    "verify_reply": m.VerifyReply(match=True, confidence=0.8, reason="category and colour",
                                  meta=META),
    "embed_request": m.EmbedRequest(texts=["toilet", "bathroom"], deadline_ms=2000),
    "embed_reply": m.EmbedReply(
        vectors=NDArray.from_numpy(np.array([[0.6, 0.8], [1.0, 0.0]], dtype=np.float32)),
        meta=META),
    "frame_detection": m.FrameDetection(label="nightstand", score=0.75),
    "frame_score_request": m.FrameScoreRequest(
        target="bed", detections=[m.FrameDetection(label="bed", score=0.9),
                                  m.FrameDetection(label="lamp", score=0.5)],
        image_jpeg=b"\xff\xd8\xff\xd9", deadline_ms=2000),
    "frame_score_reply": m.FrameScoreReply(score=0.9, reason="bed seen (0.90)", meta=META),
    "goal_relation": m.GoalRelation(kind="near", category="bookshelf"),
    "goal": m.Goal(category="armchair", attributes={"color": "blue", "size": "small"},
                   relations=[m.GoalRelation(kind="near", category="bookshelf")],
                   room="study", text="the small blue armchair next to the bookshelf in "
                                      "the study"),
    "parse_goal_request": m.ParseGoalRequest(
        text="the small blue armchair next to the bookshelf in the study",
        category="armchair", deadline_ms=2000),
    "parse_goal_reply": m.ParseGoalReply(
        goal=m.Goal(category="armchair", attributes={"color": "blue"}, room="study"),
        meta=META),
    "planner_summary_request": m.PlannerSummaryRequest(episode_uid="e0.1"),
    "planner_summary": m.PlannerSummary(
        episode_uid="e0.1", agent="hsg", steps=40,
        decisions={"spin": 12, "explore": 25, "stop_at_target": 1, "approach": 2},
        choices={"visit_zone": 2, "visit_unexplored": 1},
        as_greedy={"visit_zone/same": 2, "visit_unexplored/different": 1},
        watchdogs={"frontiers_given_up": 1, "spots_given_up": 1},
        act_ms_p50=3.5, act_ms_p90=12.25, act_ms_max=41.0, answer_waits={"priors": 2},
        trace=[_DECISION]),
    "node_option": _OPTION,
    "graph_level": _LEVEL,
    "graph_decision": _DECISION_XY,
    "gateway_stats_request": m.GatewayStatsRequest(),
    "gateway_stats": m.GatewayStats(
        queue_depth=2, in_flight=1, max_queue=32, cache_hit_rate=0.5, cache_entries=10,
        procedures={"prior": m.ProcedureStats(
            requests=4, answered=3, cache_hits=2, errors={"timeout": 1}, latency_p50_ms=1.5,
            latency_p90_ms=3.0, latency_p99_ms=4.0)},
        backends={"offline": "closed"}, routes={"prior": "offline"}),
}


HISTORY = HERE / "history"


def main() -> None:
    for name, message in SAMPLES.items():
        path = HERE / f"{name}.msgpack"
        data = encode(message)
        if path.is_file():
            if path.read_bytes() == data:
                continue
            HISTORY.mkdir(exist_ok=True)
            n = len(list(HISTORY.glob(f"{name}.*.msgpack")))
            path.rename(HISTORY / f"{name}.{n}.msgpack")
        path.write_bytes(data)
        print(f"wrote {name}.msgpack")


if __name__ == "__main__":
    main()
