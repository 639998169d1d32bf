"""The visual geometry of a scene packed for the HTML playback: each distinct mesh stored once.

A scene's visual model holds one geometry object per link visual; robots built from one URDF
share their mesh files. Here each distinct shape (a mesh file at a scale, or a primitive with its
dimensions) becomes one `PackedMesh`, whatever the number of objects that show it; an object is
an `Instance`: which mesh, which robot, drawn in which colour. A mesh is stored as parts of one
colour each (a Collada file keeps its own materials unless the URDF overrides them), its
vertices merged where they coincide, positions quantized to 16 bits over the part's bounding box
and indices in the smallest unsigned type; the page computes the normals. `encode` deflates the
bytes and writes them as base64 text, which the page inflates with the browser's own
`DecompressionStream`.
"""

from __future__ import annotations

import base64
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ...errors import ViewerError
from ..interrupts import signals_wait

with signals_wait():  # trimesh catches BaseException around its imports (a Ctrl-C waits)
    import trimesh

_SPHERE_SUBDIVISIONS = 3
_CYLINDER_SECTIONS = 32


@dataclass(frozen=True)
class Instance:
    """One geometry object of the visual model: its mesh, owner and colour (RGBA, 0-1).

    The colour is the URDF's; it replaces the mesh's own colours when `override` (primitives,
    or a URDF material that overrides), else it colours only the parts that have none.
    """

    name: str
    mesh: int
    owner: str
    color: tuple[float, ...]
    override: bool


@dataclass(frozen=True)
class PackedMesh:
    """A distinct shape: parts of one colour each, as encoded buffers (see `encode`)."""

    key: str
    parts: tuple[dict[str, Any], ...]


def encode(values: np.ndarray) -> dict[str, Any]:
    """A little-endian array as {dtype, shape, data}: its bytes deflated, then base64."""
    array = np.ascontiguousarray(values)
    data = base64.b64encode(zlib.compress(array.astype(array.dtype.newbyteorder("<")).tobytes(), 9))
    return {"dtype": array.dtype.name, "shape": list(array.shape), "data": data.decode("ascii")}


def _quantized_part(mesh: trimesh.Trimesh, rgba: np.ndarray | None) -> dict[str, Any]:
    """Positions as uint16 over the bounding box (0.2 m: 3 um steps), indices uint16/uint32."""
    low, high = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    span = np.maximum(high - low, 1e-9)
    positions = np.round((mesh.vertices - low) / span * 65535.0).astype(np.uint16)
    index_type = np.uint16 if len(mesh.vertices) <= 65536 else np.uint32
    return {
        "low": low.tolist(),
        "span": span.tolist(),
        "color": None if rgba is None else [float(c) for c in rgba],
        "position": encode(positions),
        "index": encode(mesh.faces.astype(index_type)),
    }


def _primitive(shape: Any) -> tuple[str, trimesh.Trimesh] | None:
    """Key and triangle mesh of an hpp-fcl primitive (axes as in hpp-fcl: cylinders along z).

    The mesh is split along its sharp edges (a box's, a cylinder's rims), so that the normals
    the page computes per vertex shade its faces flat.
    """
    if isinstance(shape, pin.hppfcl.Box):
        size = 2.0 * np.asarray(shape.halfSide)
        return f"box{size.tolist()}", trimesh.creation.box(extents=size)
    if isinstance(shape, pin.hppfcl.Sphere):
        mesh = trimesh.creation.icosphere(_SPHERE_SUBDIVISIONS, radius=shape.radius)
        return f"sphere{shape.radius}", mesh
    if isinstance(shape, pin.hppfcl.Cylinder):
        height = 2.0 * shape.halfLength
        mesh = trimesh.creation.cylinder(shape.radius, height, sections=_CYLINDER_SECTIONS)
        return f"cylinder{[shape.radius, height]}", mesh
    if isinstance(shape, pin.hppfcl.Capsule):
        height = 2.0 * shape.halfLength
        mesh = trimesh.creation.capsule(height, shape.radius, count=[_CYLINDER_SECTIONS] * 2)
        return f"capsule{[shape.radius, height]}", mesh
    return None


def _file_parts(path: str, scale: np.ndarray) -> list[tuple[trimesh.Trimesh, np.ndarray | None]]:
    """The sub-meshes of a mesh file, merged by colour, scaled; raises `ViewerError`."""
    try:
        with signals_wait():
            loaded = trimesh.load(path, force="scene")
    except Exception as e:  # trimesh raises bare exceptions of several kinds
        raise ViewerError(
            f"the mesh {path} does not load for the playback ({type(e).__name__}: {e}); check "
            "the file or replace it in the URDF"
        ) from None
    if not isinstance(loaded, trimesh.Scene):
        raise ViewerError(f"the mesh {path} holds no triangles; check the file")
    by_color: dict[tuple[int, ...] | None, list[trimesh.Trimesh]] = {}
    for mesh in loaded.dump():
        if isinstance(mesh, trimesh.Trimesh) and len(mesh.faces):
            by_color.setdefault(_color_of(mesh), []).append(mesh)
    parts = []
    for color, meshes in by_color.items():
        merged = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
        assert isinstance(merged, trimesh.Trimesh)  # a concatenation of triangle meshes
        merged.merge_vertices()
        merged.apply_scale(scale)
        rgba = None if color is None else np.asarray(color, dtype=float) / 255.0
        parts.append((merged, rgba))
    return parts


def _color_of(mesh: trimesh.Trimesh) -> tuple[int, ...] | None:
    """The RGBA (0-255) of a sub-mesh's material or vertex colours, if it has one."""
    visual = mesh.visual
    material = getattr(visual, "material", None)
    if material is not None:
        color = getattr(material, "baseColorFactor", None)
        if color is None:
            color = getattr(material, "main_color", None)
        return None if color is None else tuple(int(c) for c in color)
    if visual is not None and visual.kind in ("vertex", "face"):
        return tuple(int(c) for c in getattr(visual, "main_color"))  # noqa: B009 (a union)
    return None


def _owner(name: str, owners: list[str]) -> str:
    """The robot (or 'object') whose prefix names a geometry object."""
    for owner in owners:
        if name.startswith(f"{owner}/"):
            return owner
    return "object"


def pack_visuals(
    visual_model: pin.GeometryModel, owners: list[str]
) -> tuple[list[PackedMesh], list[Instance]]:
    """Each distinct mesh of `visual_model` once, and one instance per geometry object.

    Raises:
        ViewerError: A geometry is neither a mesh file nor a box, sphere, cylinder or capsule, or
            a mesh file does not load.
    """
    meshes: list[PackedMesh] = []
    index_of: dict[str, int] = {}
    instances = []
    for obj in visual_model.geometryObjects:
        key, parts, primitive = _shape_of(obj)
        if key not in index_of:
            index_of[key] = len(meshes)
            meshes.append(PackedMesh(key, tuple(_quantized_part(m, c) for m, c in parts())))
        color = tuple(float(c) for c in obj.meshColor)
        owner = _owner(obj.name, owners)
        override = primitive or bool(obj.overrideMaterial)
        instances.append(Instance(obj.name, index_of[key], owner, color, override))
    return meshes, instances


def _shape_of(obj: pin.GeometryObject):
    """A geometry object's shape: its key, a function making its coloured parts, if primitive."""
    primitive = _primitive(obj.geometry)
    if primitive is not None:
        key, mesh = primitive
        return key, lambda: [(mesh.smooth_shaded, None)], True
    if obj.meshPath and obj.meshPath.lower().endswith((".dae", ".stl", ".obj", ".ply", ".glb")):
        scale = np.asarray(obj.meshScale, dtype=float)
        return f"{obj.meshPath}@{scale.tolist()}", lambda: _file_parts(obj.meshPath, scale), False
    raise ViewerError(
        f"the visual geometry {obj.name} ({type(obj.geometry).__name__}, {obj.meshPath!r}) cannot "
        "be drawn in the playback; give the link a mesh file (.dae, .stl, .obj) or a box, "
        "sphere, cylinder or capsule"
    )
