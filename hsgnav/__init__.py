"""hsgnav: zero-shot semantic navigation with an online hierarchical 3D scene graph.

The shared package: message contracts, the Zenoh runtime, scene and episode formats,
navigation geometry, evaluation, the launcher and the ``hsgnav`` command line.
Services under ``services/`` import this package and never each other.
"""

__version__ = "0.1.0"
CONTRACT_MAJOR = 1
