"""Rendering: the rasteriser (`render`, `Renderer`, `render_file`), the glass ray tracer, cameras,
walls. Public API: `tifluid.render.render(vertices, faces, ...)`. Taichi loads only when a
renderer is asked for."""
import importlib

_EXPORTS = {"render": "raster", "Renderer": "raster", "render_file": "raster", "SHADINGS": "raster", "Camera": "camera"}


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
