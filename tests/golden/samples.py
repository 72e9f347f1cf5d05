"""The messages behind the golden msgpack files (one per wire type).

``python -m tests.golden.samples`` rewrites the ``*.msgpack`` files; do that only for a
deliberate, additive change of contract ``@v1`` and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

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


SAMPLES: dict[str, m.Message] = {
    "error_reply": m.ErrorReply(code=m.ErrorCode.BAD_REQUEST, message="invalid StepRequest",
                                field="action", key="hsgnav/@v1/r/sim/@rpc/step"),
    "info_request": m.InfoRequest(),
    "service_info": m.ServiceInfo(name="sim", version="0.1.0", contract_major=1,
                                  config_digest="0123456789abcdef", started_at_ns=10**18,
                                  pid=42, robot="robot0", counters={"sim.step.requests": 3}),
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
                                 collided=True, done=False, **_frame_arrays()),
    "episode_status": m.EpisodeStatus(episode_uid="e0.1", episode_id="e0", step=21,
                                      done=True, reason="stop"),
    "episode_metrics": m.EpisodeMetrics(
        episode_uid="e0.1", episode_id="e0", scene_id="two_rooms", object_category="bed",
        success=True, success_0_2m=True, spl=0.95, spl_0_2m=0.95, soft_spl=0.9, dtg_m=0.05,
        d0_m=4.5, path_length_m=4.75, steps=21, collisions=0, stop_called=True),
    "metrics_request": m.MetricsRequest(episode_uid="e0.1"),
    "ground_truth_request": m.GroundTruthRequest(episode_uid="e0.1"),
    "ground_truth_reply": m.GroundTruthReply(
        episode_uid="e0.1", goal_object_ids=["o2"], origin_xy_m=(-0.5, -0.5), cell_m=0.05,
        distance_to_goal_m=NDArray.from_numpy(np.array([[0.0, np.inf]], dtype=np.float32)),
        navigable=NDArray.from_numpy(np.array([[True, False]]))),
}


def main() -> None:
    for name, message in SAMPLES.items():
        (HERE / f"{name}.msgpack").write_bytes(encode(message))
        print(f"wrote {name}.msgpack")


if __name__ == "__main__":
    main()
