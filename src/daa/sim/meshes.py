"""Lighter visual meshes: the robots' visual meshes decimated once and cached on disk.

Software rendering time is dominated by the ~341k triangles of the arms' and grippers'
visual meshes; collision meshes (what physics uses) are never touched. A decimated copy
of each heavy visual mesh is written once to the cache (atomically, so parallel workers
may race) and the compiled scene's XML points at it.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np


def cache_dir() -> Path:
    """Where decimated meshes live: $DAA_CACHE/meshes, else ~/.cache/daa/meshes."""
    root = os.environ.get("DAA_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME", os.path.expanduser("~/.cache")), "daa"
    )
    return Path(root) / "meshes"


def _is_visual(geom: ET.Element) -> bool:
    return geom.get("contype") == "0" and geom.get("conaffinity") == "0"


def decimate_mesh_file(src: Path, max_faces: int, out_dir: Path) -> Path:
    """Path of a copy of mesh `src` with at most ~`max_faces` triangles (cached by content)."""
    import fast_simplification
    import trimesh

    stat = src.stat()
    key = hashlib.sha1(f"v2:{src.resolve()}:{stat.st_size}:{stat.st_mtime_ns}:{max_faces}".encode()).hexdigest()[:16]
    out = out_dir / f"{src.stem}-{key}.stl"
    if out.exists():
        return out
    loaded = trimesh.load(src, force="mesh", process=False)
    # Geometry only: vertices split by normals/UVs would make the decimation tear holes.
    mesh = trimesh.Trimesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), process=False)
    mesh.merge_vertices(digits_vertex=6)
    mesh.remove_unreferenced_vertices()
    points, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    if len(faces) > max_faces:
        points, faces = fast_simplification.simplify(points, faces, target_reduction=1 - max_faces / len(faces))
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".stl", dir=out_dir)
    os.close(fd)
    trimesh.Trimesh(points, faces, process=False).export(tmp)
    os.replace(tmp, out)
    return out


def decimate_visual_meshes(xml: str, max_faces: int, out_dir: Path | None = None) -> str:
    """Rewrite an MJCF string so meshes used only by visual geoms point at decimated copies.

    A mesh also used by a collision geom keeps its file (physics must not change); one
    already under `max_faces` triangles is copied unchanged into the cache.
    """
    if max_faces <= 0:
        return xml
    out_dir = out_dir or cache_dir()
    root = ET.fromstring(xml)
    visual, collision = set(), set()
    for geom in root.iter("geom"):
        name = geom.get("mesh")
        if name is not None:
            (visual if _is_visual(geom) else collision).add(name)
    for mesh in root.iter("mesh"):
        name, file = mesh.get("name"), mesh.get("file")
        if name in visual and name not in collision and file and Path(file).suffix.lower() in (".obj", ".stl"):
            src = Path(file)
            if src.exists():
                mesh.set("file", str(decimate_mesh_file(src, max_faces, out_dir)))
    return ET.tostring(root, encoding="unicode")
