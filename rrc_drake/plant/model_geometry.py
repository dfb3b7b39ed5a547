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
- ``plant.link_collisions: true``: the collision elements stay, after a check that names every link whose
  collision mesh Drake's contact cannot use, with the remedy for any model.

Two more problems in parts the run does not use are filtered out of the text in both cases, each with a
model note (:mod:`.model_notes`: once in the run's output and in metrics.json ``model_notes``):

- a ``<visual>`` whose mesh file Drake cannot open (missing, or of an unknown package) is dropped;
- a URDF material defined again with a different colour (Drake refuses it: "Material 'carbon_fiber' was
  previously defined", the Kinova Jaco of example-robot-data) is renamed where it is redefined.

The filtered text keeps a map from its lines to the model file's, so that a parser error names the file's
own line (:func:`parse_model`). A file that needs no filtering is parsed as it is.
"""

import logging
import re
import xml.etree.ElementTree as ET
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from pydrake.multibody.parsing import PackageMap, Parser
from pydrake.multibody.tree import ModelInstanceIndex

#: The mesh formats Drake's contact geometry (MakeConvexHull) reads.
CONTACT_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")

#: The logger on which the filtering's notes are said (:mod:`.model_notes` collects them with Drake's).
NOTES_LOGGER = "rrc_drake.model_text"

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
    textures = [t for t in root.iter("texture") if t.get("filename")]
    for element in _mesh_paths(root) + textures:
        value = element.get("filename") if element.tag == "texture" else _get(element)
        if "://" in value:
            continue
        absolute = (folder / value).resolve().as_uri()
        if element.tag in ("mesh", "texture"):
            element.set("filename", absolute)
        else:
            element.text = absolute


def _links_with_collisions(root: ET.Element) -> list[tuple[ET.Element, ET.Element]]:
    """(link, collision) pairs of URDF (``robot/link``) and SDFormat (``model/link``, nested) models."""
    return [(link, c) for link in root.iter("link") for c in link.findall("collision")]


@dataclass
class ModelText:
    """The model's text as the parser gets it (:func:`model_text`).

    Attributes:
        text: the filtered URDF/SDFormat text.
        file_type: "urdf" or "sdf".
        lines: line of ``text`` → line of the model file, for each element's start tag.
        notes: what the filtering changed that the run's report says (dropped visual meshes, renamed
            materials); logged on :data:`NOTES_LOGGER` when the text is parsed.
    """

    text: str
    file_type: str
    lines: dict[int, int]
    notes: list[str] = field(default_factory=list)

    def file_line(self, line: int) -> int:
        """The model file's line of ``text``'s line ``line`` (the nearest element start at or before it)."""
        before = [k for k in self.lines if k <= line]
        return self.lines[max(before)] if before else line


def _read_with_lines(source: Path | str) -> tuple[ET.Element, dict[ET.Element, int]] | None:
    """The XML root of a file (a Path) or of a text (a str), and the line of each element's start tag (as
    expat reports it); None if it is not XML. Comments are not kept (ElementTree's default)."""
    try:
        text = source.read_bytes() if isinstance(source, Path) else source.encode("utf-8")
    except OSError:
        return None
    if isinstance(source, Path) and _read(source) is None:  # registers the namespace prefixes
        return None
    builder, lines = ET.TreeBuilder(), {}
    expat = xml.parsers.expat.ParserCreate(namespace_separator="}")

    def name(raw: str) -> str:
        return "{" + raw if "}" in raw else raw

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = builder.start(name(tag), {name(k): v for k, v in attrs.items()})
        lines[element] = expat.CurrentLineNumber

    expat.StartElementHandler = start
    expat.EndElementHandler = lambda tag: builder.end(name(tag))
    expat.CharacterDataHandler = builder.data
    expat.buffer_text = True
    try:
        expat.Parse(text, True)
    except xml.parsers.expat.ExpatError:
        return None
    return builder.close(), lines


def _colour_key(material: ET.Element) -> tuple:
    """What a material definition says (its children's tags and attributes, numbers as numbers)."""

    def value(text: str) -> tuple:
        try:
            return tuple(float(v) for v in text.split())
        except ValueError:
            return (text,)

    return tuple(
        (child.tag, tuple(sorted((k, value(v)) for k, v in child.attrib.items())))
        for child in material
        if isinstance(child.tag, str)
    )


def _rename_materials(root: ET.Element) -> list[str]:
    """URDF materials defined again with a different colour get a name per colour (Drake refuses a second,
    different definition of a name; a material named without a definition keeps the first one)."""
    names = {m.get("name") for m in root.iter("material") if m.get("name")}
    colours: dict[str, dict[tuple, str]] = {}  # name → colour → the name it is defined under
    for material in (m for m in root.iter("material") if m.get("name") and len(m)):
        name, key = material.get("name"), _colour_key(material)
        known = colours.setdefault(name, {key: name})
        if key not in known:
            k = 2
            while f"{name}_{k}" in names:
                k += 1
            known[key] = f"{name}_{k}"
            names.add(known[key])
        material.set("name", known[key])
    return [
        f"visual material {name!r} is defined with {len(known)} colours: renamed "
        f"{', '.join(repr(n) for n in list(known.values())[1:])} where redefined (only the drawn colours "
        "depend on it)"
        for name, known in colours.items()
        if len(known) > 1
    ]


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" if count == 1 else f"{count} {word}s"


def _readable(value: str, folder: Path, package_map: PackageMap | None) -> bool:
    """Whether a mesh path (relative to ``folder``, absolute, or a URL) names a file Drake can open."""
    try:
        if value.startswith("file://"):
            path = Path(value[len("file://") :])
        elif "://" in value:
            if package_map is None:
                return True  # nothing to resolve it with: leave it to the parser
            path = Path(package_map.ResolveUrl(value))
        else:
            path = folder / value
    except (RuntimeError, ValueError):  # Drake's, for an unknown package
        return False
    return path.is_file()


def _drop_unreadable_visuals(root: ET.Element, folder: Path, package_map: PackageMap | None) -> list[str]:
    """Removes the visual elements whose mesh file Drake cannot open (missing, or of an unknown package)."""
    dropped = []
    for link in root.iter("link"):
        for visual in link.findall("visual"):
            bad = [_get(e) for e in _mesh_paths(visual) if not _readable(_get(e), folder, package_map)]
            if bad:
                link.remove(visual)
                dropped.append(f"{link.get('name')!r} ({', '.join(Path(b).name for b in bad)})")
    if not dropped:
        return []
    return [
        f"{_plural(len(dropped), 'visual mesh')} Drake cannot open dropped for the run (not found): link "
        f"{', '.join(dropped)}; the animations draw those links without them"
    ]


def model_text(path: Path, link_collisions: bool, package_map: PackageMap | None = None) -> ModelText | None:
    """The model's text with what the run does not use and Drake would refuse filtered out (module
    docstring): its ``<collision>`` elements unless ``link_collisions``, visual meshes Drake cannot open,
    materials defined twice with different colours renamed. None if nothing needs filtering (or the file
    is not a URDF/SDFormat file): parse the file itself then."""
    file_type = _FILTERED_TYPES.get(path.suffix.lower())
    read = _read_with_lines(path) if file_type else None
    if read is None:
        return None
    root, file_lines = read
    pairs = [] if link_collisions else _links_with_collisions(root)
    for link, collision in pairs:
        link.remove(collision)
    notes = _drop_unreadable_visuals(root, path.parent, package_map)
    if file_type == "urdf":
        notes += _rename_materials(root)
    if not pairs and not notes:
        return None
    _make_urls(root, path.parent)
    text = ET.tostring(root, encoding="unicode")
    reread = _read_with_lines(text)
    lines: dict[int, int] = {}
    if reread is not None:  # the kept elements, in document order, in both trees
        for ours, theirs in zip(reread[0].iter(), root.iter(), strict=False):
            lines.setdefault(reread[1][ours], file_lines.get(theirs, 0))
    return ModelText(text, file_type, lines, notes)


def text_without_collisions(path: Path) -> tuple[str, str] | None:
    """The model's text without its ``<collision>`` elements, and its file type ("urdf" or "sdf"); None if
    nothing needs filtering (:func:`model_text`)."""
    filtered = model_text(path, link_collisions=False)
    return None if filtered is None else (filtered.text, filtered.file_type)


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


def _in_file_lines(message: str, path: Path, filtered: ModelText) -> str:
    """Drake's message about the filtered text with its lines made the model file's own."""
    return re.sub(
        r"<literal-string>\.\w+:(\d+)",
        lambda m: f"{path}:{filtered.file_line(int(m.group(1)))}",
        message,
    )


def parse_model(parser: Parser, path: Path, link_collisions: bool) -> list[ModelInstanceIndex]:
    """Parses the model at ``path`` as :func:`model_text` filters it, with its collision geometry only if
    ``link_collisions`` (:func:`check_collision_meshes` comes first then).

    Raises:
        RuntimeError: Drake's, for a model it cannot parse, naming the model file's own line.
    """
    filtered = model_text(path, link_collisions, parser.package_map())
    if filtered is None:
        return parser.AddModels(str(path))
    for note in filtered.notes:
        logging.getLogger(NOTES_LOGGER).warning(note)
    try:
        return parser.AddModelsFromString(filtered.text, filtered.file_type)
    except RuntimeError as e:
        raise RuntimeError(_in_file_lines(str(e), path, filtered)) from e


def mimic_joints(path: Path) -> dict[str, str]:
    """Joint → the joint it mimics (a coupler constraint), as the model file states it: URDF ``<mimic
    joint=…>``, SDFormat ``<axis><mimic joint=…>`` and Drake's ``<drake:mimic joint=…>``; empty for a file
    that is not XML."""
    root = _read(path)
    if root is None:
        return {}
    found = {}
    for joint in root.iter("joint"):
        for element in joint.iter():
            tag = element.tag if isinstance(element.tag, str) else ""
            if element is not joint and (tag == "mimic" or tag.endswith("}mimic")) and joint.get("name"):
                found[joint.get("name")] = element.get("joint") or "?"
    return found
