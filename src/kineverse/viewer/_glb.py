"""Converting geometry for the browser: mesh files and primitives as GLB documents (with
the file's own materials, made non-metallic) and as plain triangles."""

from __future__ import annotations

import io
import json
import struct
from typing import Any

import numpy as np

from ..errors import GeometryError
from ..kinematics import Box, Capsule, Cylinder, Geometry, Mesh, Sphere

__all__ = ["glb_of", "load_file", "merged", "non_metallic", "triangles_of"]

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


def glb_of(geometry: Geometry, loaded: Any = None) -> bytes:
    """A GLB document of ``geometry`` (a mesh: of its file as ``loaded`` by trimesh)."""
    import trimesh

    if isinstance(geometry, Mesh):
        scene = trimesh.Scene(loaded) if isinstance(loaded, trimesh.Trimesh) else loaded
        scene = merged(scene)
        if geometry.scale != (1.0, 1.0, 1.0):
            scene.apply_transform(np.diag([*geometry.scale, 1.0]))
    else:
        mesh = _primitive(geometry)
        mesh.visual.face_colors = (*PRIMITIVE_RGB, 255)
        scene = trimesh.Scene(mesh)
    out = io.BytesIO()
    scene.export(out, file_type="glb")
    glb = out.getvalue()
    if isinstance(geometry, Mesh) and geometry.filename.lower().endswith((".glb", ".gltf")):
        return glb  # a glTF source says what it means
    return non_metallic(glb)


def merged(scene: Any) -> Any:
    """A copy of a trimesh scene; its parts in one mesh coloured per vertex if none has a
    texture (OBJ files have a part per material: one draw call each in the browser)."""
    import trimesh

    parts = []
    for node in scene.graph.nodes_geometry:
        T, name = scene.graph[node]
        part = scene.geometry[name]
        if not isinstance(part, trimesh.Trimesh) or _textured(part.visual):
            return scene.copy()
        colour = _colour(part.visual)
        part = part.copy()
        part.apply_transform(T)
        part.visual = trimesh.visual.ColorVisuals(part, face_colors=colour)
        parts.append(part)
    if len(parts) < 2:
        return scene.copy()
    return trimesh.Scene(trimesh.util.concatenate(parts))


def _textured(visual: Any) -> bool:
    material = getattr(visual, "material", None)
    images = ("image", "baseColorTexture")
    return getattr(visual, "uv", None) is not None and any(
        getattr(material, k, None) is not None for k in images
    )


def _colour(visual: Any) -> np.ndarray:
    """RGBA of a part's faces: its material's colour, or its own face colours."""
    material = getattr(visual, "material", None)
    if material is not None:
        return np.asarray(material.main_color, dtype=np.uint8)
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
