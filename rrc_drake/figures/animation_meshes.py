"""Light visual meshes for the saved Meshcat pages: Collada visuals decimated once per process.

Why: Meshcat embeds each visual mesh file in every page (``Meshcat.StaticHtml``), once per geometry: the
Panda's ten ``.dae`` files (10.5 MB, 134 000 triangles, the finger twice) made a 16.6 MB page that a browser
opens slowly. :func:`lighten_meshes` replaces, in the Meshcat scene, every illustration geometry that is a
``.dae`` mesh by its decimated parts: one Wavefront ``.obj`` per material (the part's diffuse colour as the
object's colour), with the vertices clustered on a grid of :data:`CELL_M` (vertex clustering: the vertices in
one cell merge into their mean, triangles that collapse are dropped). Call it after the run (the visualizer
has sent its objects) and before ``StaticHtml``. Only what the page shows changes: the plant, its
collision geometry and the simulation do not see the visuals.

STL visuals (the xArm7's), which Meshcat does not draw at all, are read (binary or ASCII), decimated the
same way and shown as ``.obj`` in the geometry's own colour. The Collada reader covers what the Panda's
files use: ``<triangles>`` with a VERTEX input, nodes with a
``<matrix>`` (nested nodes compose), ``<instance_geometry>`` with bound materials whose effect has a diffuse
``<color>``; a file it cannot read stays as it is.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.geometry import Mesh, Meshcat, Rgba, Role, SceneGraph

#: The vertex-clustering grid [m]: 6 mm keeps the Panda's outline, its triangles 134 300 → 37 356.
CELL_M = 6e-3
#: Where the visualizer's objects are in the Meshcat tree (MeshcatVisualizerParams' default prefix).
VISUALIZER_PREFIX = "/drake/visualizer"
_DEFAULT_RGBA = (0.9, 0.9, 0.9, 1.0)
#: The visual mesh formats replaced in the page.
LIGHTENED = (".dae", ".stl")
_CACHE: dict[tuple[str, float], list[tuple[Path, tuple[float, ...]]]] = {}
_FOLDER: tempfile.TemporaryDirectory | None = None


def _tag(root: ET.Element, name: str) -> str:
    return root.tag.split("}")[0] + "}" + name if root.tag.startswith("{") else name


def _colors(root: ET.Element) -> dict[str, tuple[float, ...]]:
    """material id → diffuse RGBA."""
    q = lambda name: _tag(root, name)  # noqa: E731 (the Collada namespace)
    effects = {}
    for effect in root.iter(q("effect")):
        color = next((c for d in effect.iter(q("diffuse")) for c in d.iter(q("color"))), None)
        if color is not None and color.text:
            effects[effect.get("id")] = tuple(float(v) for v in color.text.split()[:4])
    out = {}
    for material in root.iter(q("material")):
        instance = material.find(q("instance_effect"))
        if instance is not None:
            out[material.get("id")] = effects.get(instance.get("url", "").lstrip("#"), _DEFAULT_RGBA)
    return out


def _triangles(root: ET.Element, geometry: ET.Element, materials: dict[str, str]):
    """(material id, (k, 3) vertex positions of k/3 triangles… as an (N, 3, 3) array) of one geometry."""
    q = lambda name: _tag(root, name)  # noqa: E731
    mesh = geometry.find(q("mesh"))
    sources = {
        s.get("id"): np.array(s.find(q("float_array")).text.split(), dtype=float).reshape(-1, 3)
        for s in mesh.iter(q("source"))
        if s.find(q("float_array")) is not None
    }
    vertices = {}
    for v in mesh.iter(q("vertices")):
        position = next(i for i in v.iter(q("input")) if i.get("semantic") == "POSITION")
        vertices[v.get("id")] = sources[position.get("source").lstrip("#")]
    for tri in mesh.iter(q("triangles")):
        inputs = tri.findall(q("input"))
        stride = 1 + max(int(i.get("offset")) for i in inputs)
        vertex = next(i for i in inputs if i.get("semantic") == "VERTEX")
        positions = vertices[vertex.get("source").lstrip("#")]
        p = np.array(tri.find(q("p")).text.split(), dtype=np.int64).reshape(-1, stride)
        index = p[:, int(vertex.get("offset"))].reshape(-1, 3)
        yield materials.get(tri.get("material"), tri.get("material")), positions[index]


def read_collada(filename: str) -> dict[str, tuple[np.ndarray, tuple[float, ...]]]:
    """material id → ((N, 3, 3) triangles in the file's frame [m], diffuse RGBA) of a Collada file."""
    root = ET.parse(filename).getroot()
    q = lambda name: _tag(root, name)  # noqa: E731
    unit = root.find(f"{q('asset')}/{q('unit')}")
    scale = float(unit.get("meter", 1.0)) if unit is not None else 1.0
    colors = _colors(root)
    geometries = {g.get("id"): g for g in root.iter(q("geometry"))}
    parts: dict[str, list[np.ndarray]] = {}

    def visit(node: ET.Element, X: np.ndarray) -> None:
        matrix = node.find(q("matrix"))
        if matrix is not None:
            X = X @ np.array(matrix.text.split(), dtype=float).reshape(4, 4)
        for instance in node.findall(q("instance_geometry")):
            bound = {
                m.get("symbol"): m.get("target", "").lstrip("#")
                for m in instance.iter(q("instance_material"))
            }
            geometry = geometries[instance.get("url").lstrip("#")]
            for material, tris in _triangles(root, geometry, bound):
                p = tris.reshape(-1, 3) @ X[:3, :3].T + X[:3, 3]
                parts.setdefault(material, []).append(scale * p.reshape(-1, 3, 3))
        for child in node.findall(q("node")):
            visit(child, X)

    for scene in root.iter(q("visual_scene")):
        for node in scene.findall(q("node")):
            visit(node, np.eye(4))
    return {m: (np.concatenate(t), colors.get(m, _DEFAULT_RGBA)) for m, t in parts.items()}


def read_stl(filename: str) -> np.ndarray:
    """The triangles (N, 3, 3) [the file's units] of a binary or ASCII STL file.

    Raises:
        ValueError: the file is neither.
    """
    data = Path(filename).read_bytes()
    if len(data) >= 84:
        count = int.from_bytes(data[80:84], "little")
        if len(data) == 84 + 50 * count:  # binary: header, count, then (normal, 3 vertices, attribute) each
            record = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
            return np.frombuffer(data, dtype=record, count=count, offset=84)["vertices"].astype(float)
    try:
        lines = data.decode("ascii").splitlines()
    except UnicodeDecodeError as e:
        raise ValueError(f"{filename}: not an STL file") from e
    vertices = [line.split()[1:4] for line in lines if line.strip().startswith("vertex")]
    if not vertices or len(vertices) % 3:
        raise ValueError(f"{filename}: not an STL file (no whole triangles)")
    return np.array(vertices, dtype=float).reshape(-1, 3, 3)


def decimate(triangles: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3), faces (F, 3)) of ``triangles`` (N, 3, 3) after vertex clustering on a grid of
    ``cell`` [m]: each occupied cell's vertices merge into their mean; collapsed and repeated faces go."""
    points = triangles.reshape(-1, 3)
    keys = np.floor(points / cell).astype(np.int64)
    _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.reshape(-1)
    vertices = np.zeros((len(counts), 3))
    np.add.at(vertices, cluster, points)
    vertices /= counts[:, None]
    faces = cluster.reshape(-1, 3)
    ok = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    faces = faces[ok]
    _, first = np.unique(np.sort(faces, axis=1), axis=0, return_index=True)
    faces = faces[np.sort(first)]
    used, faces = np.unique(faces, return_inverse=True)
    return vertices[used], faces.reshape(-1, 3)


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in vertices]  # 0.1 mm: finer than the grid
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def light_parts(filename: str, cell: float = CELL_M) -> list[tuple[Path, tuple[float, ...] | None]]:
    """The decimated ``.obj`` parts of a Collada file with their colours, or of an STL file with None (the
    geometry's own colour); written once per process."""
    global _FOLDER
    key = (str(filename), float(cell))
    if key not in _CACHE:
        if _FOLDER is None:
            _FOLDER = tempfile.TemporaryDirectory(prefix="rrc-drake-meshes-")
        parts = []
        if Path(filename).suffix.lower() == ".stl":
            read = [(read_stl(filename), None)]
        else:
            read = list(read_collada(filename).values())
        for k, (triangles, rgba) in enumerate(read):
            vertices, faces = decimate(triangles, cell)
            if len(faces):
                path = Path(_FOLDER.name) / f"{len(_CACHE)}_{Path(filename).stem}_{k}.obj"
                _write_obj(path, vertices, faces)
                parts.append((path, rgba))
        _CACHE[key] = parts
    return _CACHE[key]


def lighten_meshes(meshcat: Meshcat, scene_graph: SceneGraph, cell: float = CELL_M) -> int:
    """Replaces each ``.dae`` illustration mesh in ``meshcat`` by its decimated parts, and each ``.stl`` one
    (which Meshcat does not draw at all: the xArm7's visuals) by its decimated ``.obj`` (module docstring).

    Returns:
        The number of geometries replaced.
    """
    inspector = scene_graph.model_inspector()
    replaced = 0
    for geometry in inspector.GetAllGeometryIds(Role.kIllustration):
        shape = inspector.GetShape(geometry)
        if not isinstance(shape, Mesh) or shape.extension() not in LIGHTENED or not shape.source().is_path():
            continue
        try:
            parts = light_parts(str(shape.source().path()), cell)
        except (ET.ParseError, KeyError, ValueError, AttributeError, StopIteration, OSError):
            continue  # a file this reader does not cover stays as it is
        frame = inspector.GetName(inspector.GetFrameId(geometry)).replace("::", "/")
        path = f"{VISUALIZER_PREFIX}/{frame}/{inspector.GetName(geometry).replace('::', '/')}"
        scale = shape.scale3()
        meshcat.Delete(path)
        own, default = inspector.GetIllustrationProperties(geometry), Rgba(*_DEFAULT_RGBA)
        own_rgba = default if own is None else own.GetPropertyOrDefault("phong", "diffuse", default)
        for k, (obj, rgba) in enumerate(parts):
            colour = Rgba(*rgba) if rgba is not None else own_rgba
            meshcat.SetObject(f"{path}/{k}", Mesh(str(obj), scale), colour)
        meshcat.SetTransform(path, inspector.GetPoseInFrame(geometry))
        replaced += 1
    return replaced


__all__ = ["CELL_M", "decimate", "light_parts", "lighten_meshes", "read_collada", "read_stl"]
