"""The model's own geometry: what the parser is given, so that geometry the run does not use never blocks a
model.

Drake registers a ``Mesh`` collision geometry by computing its convex hull, and ``MakeConvexHull`` reads only
``.obj``, ``.vtk`` and ``.gltf``: a model with ``.stl`` or ``.dae`` collision meshes (panda.urdf, the
xArm7's xarm7.urdf, most ROS URDFs) fails to parse into a plant registered with a SceneGraph, before any
collision geometry could be removed from it. So the geometry is chosen in the text:

- ``plant.link_collisions: false`` (the default; only the project's tip sphere touches the wall): the
  model's ``<collision>`` elements are removed from the URDF/SDFormat text in memory and the text is parsed
  with the same package map. Visual geometry stays (the animations draw it); file paths become ``file://``
  URLs (the text has no folder of its own); ``package://`` paths resolve as from the file.
- ``plant.link_collisions: true``: the file is parsed as it is, after a check that names every link whose
  collision mesh Drake's contact cannot use, with the remedy for any model.
"""

import xml.etree.ElementTree as ET
from pathlib import Path

from pydrake.multibody.parsing import Parser
from pydrake.multibody.tree import ModelInstanceIndex

#: The mesh formats Drake's contact geometry (MakeConvexHull) reads.
CONTACT_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")

#: The model formats whose text is filtered (other formats, e.g. MJCF, are parsed as they are).
_FILTERED_TYPES = {".urdf": "urdf", ".sdf": "sdf"}


def _read(path: Path) -> ET.Element | None:
    """The model's XML root, with its namespace prefixes registered so that serializing keeps them
    (Drake reads ``drake:`` tags by their prefix); None for a file that is not XML."""
    try:
        for _, (prefix, uri) in ET.iterparse(path, events=("start-ns",)):
            if prefix and not prefix.startswith("ns"):  # "ns0"… are ElementTree's own, reserved
                ET.register_namespace(prefix, uri)
        return ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return None


def _mesh_paths(element: ET.Element) -> list[ET.Element]:
    """The elements under ``element`` that hold a path: a URDF ``<mesh>`` (its ``filename`` attribute) or an
    SDFormat ``<uri>`` (its text)."""
    return [m for m in element.iter("mesh") if m.get("filename")] + [
        u for u in element.iter("uri") if (u.text or "").strip()
    ]


def _get(element: ET.Element) -> str:
    return element.get("filename") if element.tag == "mesh" else (element.text or "").strip()


def _make_urls(root: ET.Element, folder: Path) -> None:
    """Mesh paths (relative to the model file's folder, or absolute) made ``file://`` URLs: Drake takes
    only URLs in text parsed without a file."""
    for element in _mesh_paths(root):
        value = _get(element)
        if "://" in value:
            continue
        absolute = (folder / value).resolve().as_uri()
        if element.tag == "mesh":
            element.set("filename", absolute)
        else:
            element.text = absolute


def _links_with_collisions(root: ET.Element) -> list[tuple[ET.Element, ET.Element]]:
    """(link, collision) pairs of URDF (``robot/link``) and SDFormat (``model/link``, nested) models."""
    return [(link, c) for link in root.iter("link") for c in link.findall("collision")]


def text_without_collisions(path: Path) -> tuple[str, str] | None:
    """The model's text without its ``<collision>`` elements, and its file type ("urdf" or "sdf"); None if
    the file has none to remove (or is not a URDF/SDFormat file): parse the file itself then."""
    file_type = _FILTERED_TYPES.get(path.suffix.lower())
    root = _read(path) if file_type else None
    pairs = _links_with_collisions(root) if root is not None else []
    if not pairs:
        return None
    for link, collision in pairs:
        link.remove(collision)
    _make_urls(root, path.parent)
    return ET.tostring(root, encoding="unicode"), file_type


def check_collision_meshes(path: Path, model_file: str) -> None:
    """For ``plant.link_collisions: true``: every collision mesh must be one Drake's contact reads.

    Raises:
        ValueError: naming plant.link_collisions, every offending link and its mesh, and the remedy.
    """
    root = _read(path)
    if root is None:
        return
    bad = []
    for link, collision in _links_with_collisions(root):
        for element in _mesh_paths(collision):
            mesh = _get(element)
            if Path(mesh).suffix.lower() not in CONTACT_MESH_SUFFIXES:
                bad.append(f"{link.get('name')!r} ({Path(mesh).name})")
    if bad:
        raise ValueError(
            f"plant.link_collisions: the collision meshes of link {', '.join(bad)} in {model_file!r} cannot "
            f"enter Drake's contact, which reads only {', '.join(CONTACT_MESH_SUFFIXES)} meshes; give those "
            "links convex .obj collision meshes or primitive shapes (box, cylinder, sphere, capsule), or set "
            "plant.link_collisions: false (only the tip touches the wall; the model's collision geometry "
            "is then not loaded)"
        )


def parse_model(parser: Parser, path: Path, link_collisions: bool) -> list[ModelInstanceIndex]:
    """Parses the model at ``path``, with its collision geometry only if ``link_collisions`` (module
    docstring; :func:`check_collision_meshes` comes first then).

    Raises:
        RuntimeError: Drake's, for a model it cannot parse.
    """
    stripped = None if link_collisions else text_without_collisions(path)
    if stripped is None:
        return parser.AddModels(str(path))
    text, file_type = stripped
    return parser.AddModelsFromString(text, file_type)
