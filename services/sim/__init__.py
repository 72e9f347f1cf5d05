"""The simulator service: a pybullet world of a scene, rendering RGB-D and instance masks."""
