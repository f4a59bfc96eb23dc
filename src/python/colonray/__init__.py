"""colonray: rendering and analysis for CT colonography research.

A thin layer over colonray's pipeline (docs/python.md): scenes are validated and every
stage is computed exactly as by the ``colonray`` command line, and a :class:`Session`
keeps the volume, the mesh and the BVH in memory between calls.

>>> import colonray
>>> s = colonray.Session(colonray.Scene.default().set("camera.width", 256).set("camera.height", 256))
>>> frame = s.render()            # dict of numpy arrays: image, srgb, depth, normal, ...
>>> s.set("ao.samples", 16)       # only what depends on [ao] is recomputed
"""

from ._native import (  # noqa: F401
    Error,
    InternalError,
    InvalidInput,
    IoError,
    Scene,
    SceneError,
    Session,
    Volume,
    __version__,
    phantom,
    read_volume,
)

__all__ = [
    "Error",
    "InternalError",
    "InvalidInput",
    "IoError",
    "Scene",
    "SceneError",
    "Session",
    "Volume",
    "phantom",
    "read_volume",
]
