"""Navigation geometry on a 2-D grid: navigability, geodesics, view points, motion.

The pure core that the sim uses for ground truth (habitat-lab ObjectNav conventions):
``build_nav_grid`` rasterizes a scene, ``distance_field`` runs the Fast Marching Method,
``object_view_points`` gives the success region of an object, ``apply_action`` moves
the agent with the discrete habitat actions.
"""

from hsgnav.nav.geodesic import distance_field, geodesic_between, geodesic_distance_xy
from hsgnav.nav.grid import NavGrid, build_nav_grid
from hsgnav.nav.motion import ACTIONS, Pose2D, apply_action, wrap_angle_rad
from hsgnav.nav.viewpoints import goal_view_points, object_view_points

__all__ = [
    "ACTIONS", "NavGrid", "Pose2D", "apply_action", "build_nav_grid", "distance_field",
    "geodesic_between", "geodesic_distance_xy", "goal_view_points", "object_view_points",
    "wrap_angle_rad",
]
