"""Light visual meshes for the saved animations (rrc_drake.figures.animation_meshes): the Collada reader
against the files' own triangle counts, and the bounds of vertex clustering."""

import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from rrc_drake.figures.animation_meshes import decimate, light_parts, read_collada, read_stl
from rrc_drake.plant.arm_model import _example_robot_data_root

ROOT = _example_robot_data_root()
pytestmark = pytest.mark.skipif(ROOT is None, reason="example-robot-data is not installed")


def _visual(name: str) -> str:
    return str(ROOT / "robots" / "panda_description" / "meshes" / "visual" / f"{name}.dae")


@pytest.mark.parametrize("name", ["finger", "link7"])
def test_the_reader_finds_every_triangle_of_the_file(name):
    """Every <triangles count=…> of the file, grouped by material, and placed by its node's matrix."""
    root = ET.parse(_visual(name)).getroot()
    counts = sum(int(t.get("count")) for t in root.iter() if t.tag.endswith("}triangles"))
    parts = read_collada(_visual(name))
    assert sum(len(triangles) for triangles, _ in parts.values()) == counts
    for triangles, rgba in parts.values():
        assert triangles.shape[1:] == (3, 3) and np.all(np.isfinite(triangles))
        assert len(rgba) == 4 and all(0.0 <= c <= 1.0 for c in rgba)
        assert np.abs(triangles).max() < 0.3  # a Panda part: metres, not millimetres


def test_clustering_moves_no_vertex_beyond_its_cell_and_keeps_big_triangles():
    """A vertex moves to the mean of its cell (at most the cell's diagonal); triangles much larger than the
    cell keep their count; a fine mesh loses triangles."""
    rng = np.random.default_rng(1)
    big = rng.uniform(-1.0, 1.0, size=(50, 3, 3))
    vertices, faces = decimate(big, 1e-6)
    assert len(faces) == 50
    np.testing.assert_allclose(vertices[faces], big, atol=2e-6)
    triangles = read_collada(_visual("link7"))
    fine = np.concatenate([t for t, _ in triangles.values()])
    cell = 6e-3
    vertices, faces = decimate(fine, cell)
    assert 0 < len(faces) < len(fine) / 2
    nearest = np.min(np.linalg.norm(fine.reshape(-1, 1, 3)[::50] - vertices[None], axis=2), axis=1)
    assert nearest.max() <= np.sqrt(3) * cell


def test_light_parts_are_obj_files_smaller_than_the_collada_file():
    parts = light_parts(_visual("link6"))
    assert parts and all(path.suffix == ".obj" and path.stat().st_size > 0 for path, _ in parts)
    lines = parts[0][0].read_text().splitlines()
    assert lines[0].startswith("v ") and lines[-1].startswith("f ")

    assert sum(path.stat().st_size for path, _ in parts) < os.path.getsize(_visual("link6")) / 4


TETRAHEDRON = np.array(
    [[[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 0, 0], [0, 0, 1], [1, 0, 0]], [[0, 0, 0], [0, 1, 0], [0, 0, 1]],
     [[1, 0, 0], [0, 0, 1], [0, 1, 0]]], dtype=float,
)  # fmt: skip


def test_the_stl_reader_reads_binary_and_ascii_files(tmp_path):
    """The xArm7's visuals are STL, which Meshcat does not draw: the page shows them as decimated .obj."""
    record = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
    rows = np.zeros(len(TETRAHEDRON), dtype=record)
    rows["vertices"] = TETRAHEDRON
    binary = tmp_path / "t.stl"
    binary.write_bytes(bytes(80) + len(rows).to_bytes(4, "little") + rows.tobytes())
    np.testing.assert_array_equal(read_stl(str(binary)), TETRAHEDRON)
    facets = "".join(
        "facet normal 0 0 0\n outer loop\n"
        + "".join(f"  vertex {x} {y} {z}\n" for x, y, z in t)
        + " endloop\nendfacet\n"
        for t in TETRAHEDRON
    )
    ascii_file = tmp_path / "a.stl"
    ascii_file.write_text(f"solid t\n{facets}endsolid t\n")
    np.testing.assert_array_equal(read_stl(str(ascii_file)), TETRAHEDRON)
    (tmp_path / "bad.stl").write_bytes(b"\xff" * 10)
    with pytest.raises(ValueError, match="not an STL"):
        read_stl(str(tmp_path / "bad.stl"))


def test_the_xarm7_stl_visuals_become_smaller_obj_parts():
    stl = ROOT / "robots" / "xarm_description" / "meshes" / "xarm7" / "visual" / "link4.stl"
    triangles = read_stl(str(stl))
    assert len(triangles) == (os.path.getsize(stl) - 84) // 50
    ((path, rgba),) = light_parts(str(stl))
    assert rgba is None and path.suffix == ".obj"  # the geometry's own colour
    faces = sum(line.startswith("f ") for line in path.read_text().splitlines())
    assert 0 < faces < len(triangles)
