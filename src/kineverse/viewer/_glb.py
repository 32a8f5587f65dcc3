"""Converting geometry for the browser: mesh files and primitives as GLB documents (with
the file's own materials, made non-metallic; large meshes simplified for display) and as
plain triangles."""

from __future__ import annotations

import io
import json
import struct
import warnings
from typing import Any

import numpy as np

from ..errors import GeometryError
from ..kinematics import Box, Capsule, Cylinder, Geometry, Mesh, Sphere

__all__ = ["glb_of", "glb_of_parts", "load_file", "non_metallic", "parts_of", "triangles_of"]

#: RGB of primitives without a material of their own (URDF colours are not in the model).
PRIMITIVE_RGB = (176, 184, 196)


def _primitive(geometry: Geometry) -> Any:
    import trimesh

    if isinstance(geometry, Box):
        return trimesh.creation.box(extents=geometry.size)
    if isinstance(geometry, Cylinder):
        return trimesh.creation.cylinder(geometry.radius, geometry.length, sections=32)
    if isinstance(geometry, Sphere):
        return trimesh.creation.icosphere(subdivisions=3, radius=geometry.radius)
    if isinstance(geometry, Capsule):
        return trimesh.creation.capsule(height=geometry.length, radius=geometry.radius)
    raise GeometryError(f"the viewer cannot draw a {type(geometry).__name__}")


def load_file(filename: str) -> Any:
    import trimesh

    try:
        return trimesh.load(filename, process=False)
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise GeometryError(f"cannot read mesh {filename}: {exc}") from exc


def non_metallic(glb: bytes) -> bytes:
    """The GLB with ``metallicFactor`` 0 where its materials give none, and a non-metallic
    material for primitives without one.

    glTF's default is 1 (a metal, which reflects only an environment map and draws black
    without one); materials converted from OBJ/MTL, Collada or STL colours are diffuse."""
    magic, version, _ = struct.unpack_from("<4sII", glb)
    length, kind = struct.unpack_from("<I4s", glb, 12)
    if magic != b"glTF" or kind != b"JSON":
        return glb
    document = json.loads(glb[20 : 20 + length])
    changed = False
    materials = document.setdefault("materials", [])
    for material in materials:
        pbr = material.setdefault("pbrMetallicRoughness", {})
        if "metallicFactor" not in pbr:
            pbr["metallicFactor"] = 0.0
            changed = True
    bare = [p for m in document.get("meshes", []) for p in m["primitives"] if "material" not in p]
    if bare:  # a loader's default material is a metal too (STL, plain vertex colours)
        materials.append({"pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.7}})
        for primitive in bare:
            primitive["material"] = len(materials) - 1
        changed = True
    if not changed:
        return glb
    text = json.dumps(document, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)  # chunks are 4-byte aligned, JSON padded with spaces
    rest = glb[20 + length :]
    header = struct.pack("<4sII", magic, version, 12 + 8 + len(text) + len(rest))
    return header + struct.pack("<I4s", len(text), b"JSON") + text + rest


def glb_of(geometry: Geometry, loaded: Any = None, faces: int | None = None) -> bytes:
    """A GLB document of ``geometry`` (a mesh: of its file as ``loaded`` by trimesh), its
    parts in one mesh coloured per vertex where none has a texture; a mesh of more than
    ``faces`` triangles simplified to about that many (None: every triangle)."""
    import trimesh

    parts = parts_of(geometry, loaded, faces)
    if parts is not None:
        return glb_of_parts(parts)
    scene = trimesh.Scene(loaded) if isinstance(loaded, trimesh.Trimesh) else loaded.copy()
    scale = geometry.scale  # type: ignore[attr-defined]  # only meshes come here
    if scale != (1.0, 1.0, 1.0):
        scene.apply_transform(np.diag([*scale, 1.0]))
    out = io.BytesIO()
    scene.export(out, file_type="glb")
    glb = out.getvalue()
    if isinstance(geometry, Mesh) and geometry.filename.lower().endswith((".glb", ".gltf")):
        return glb  # a glTF source says what it means
    return non_metallic(glb)


def glb_of_parts(parts: list[Any]) -> bytes:
    """A GLB document of coloured triangle meshes (see :func:`parts_of`) as one mesh."""
    import trimesh

    mesh = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    out = io.BytesIO()
    trimesh.Scene(mesh).export(out, file_type="glb")
    return non_metallic(out.getvalue())


def parts_of(geometry: Geometry, loaded: Any = None, faces: int | None = None) -> list | None:
    """The geometry's triangle meshes (scaled, in the shape's frame), each coloured per face
    (its material's colour; white where the file gives none, as glTF's default); those of a
    mesh of more than ``faces`` triangles simplified, each to its share. None if a part has
    a texture or is no triangle mesh: such a file is drawn as it is."""
    import trimesh

    if not isinstance(geometry, Mesh):
        mesh = _primitive(geometry)
        mesh.visual.face_colors = (*PRIMITIVE_RGB, 255)
        return [mesh]
    scene = trimesh.Scene(loaded) if isinstance(loaded, trimesh.Trimesh) else loaded
    parts = []
    for node in scene.graph.nodes_geometry:
        T, name = scene.graph[node]
        part = scene.geometry[name]
        if not isinstance(part, trimesh.Trimesh) or _textured(part.visual):
            return None
        colour = _colour(part.visual)
        part = part.copy()
        part.apply_transform(np.diag([*geometry.scale, 1.0]) @ T)
        part.visual = trimesh.visual.ColorVisuals(part, face_colors=colour)
        parts.append(part)
    total = sum(len(p.faces) for p in parts)
    if faces is not None and total > faces:
        parts = [simplified(p, max(4, faces * len(p.faces) // total)) for p in parts]
    return [p for p in parts if len(p.faces)] or None


def simplified(part: Any, faces: int) -> Any:
    """A coloured triangle mesh with about ``faces`` triangles (quadric decimation by
    fast-simplification); unchanged if it has no more, or colours that vary per face."""
    import trimesh

    colours = np.asarray(part.visual.face_colors)
    if len(part.faces) <= faces or (colours != colours[0]).any():
        return part
    try:
        import fast_simplification  # type: ignore[import-untyped]
    except ImportError:  # an installation without the viewer extra's decimation
        warnings.warn(
            "viewer: a large mesh is drawn in full (pip install fast-simplification)",
            RuntimeWarning,
            2,
        )
        return part
    points, triangles = fast_simplification.simplify(
        np.asarray(part.vertices, dtype=np.float64),
        np.asarray(part.faces, dtype=np.int32),
        target_count=faces,
    )
    out = trimesh.Trimesh(points, triangles, process=False)
    out.visual = trimesh.visual.ColorVisuals(out, face_colors=colours[0])
    return out


def _textured(visual: Any) -> bool:
    material = getattr(visual, "material", None)
    images = ("image", "baseColorTexture")
    return getattr(visual, "uv", None) is not None and any(
        getattr(material, k, None) is not None for k in images
    )


def _colour(visual: Any) -> np.ndarray:
    """RGBA of a part's faces: its material's colour, its own face colours, or white."""
    material = getattr(visual, "material", None)
    if material is not None:
        return np.asarray(material.main_color, dtype=np.uint8)
    if not getattr(visual, "defined", True):
        return np.full(4, 255, dtype=np.uint8)
    return np.asarray(visual.face_colors, dtype=np.uint8)


def triangles_of(geometry: Geometry, loaded: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (n, 3) float32, faces (m, 3) uint32) of the scaled geometry."""
    import trimesh

    if isinstance(geometry, Mesh):
        mesh: Any = loaded.to_geometry() if isinstance(loaded, trimesh.Scene) else loaded
        if isinstance(mesh, trimesh.Scene):  # older trimesh
            mesh = mesh.dump(concatenate=True)
        vertices = np.asarray(mesh.vertices) * np.asarray(geometry.scale)
    else:
        mesh = _primitive(geometry)
        vertices = np.asarray(mesh.vertices)
    return vertices.astype(np.float32), np.asarray(mesh.faces, dtype=np.uint32)
