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

from daa.cache import cache_root


def cache_dir() -> Path:
    """Where decimated meshes live: `daa.cache.cache_root()/meshes`."""
    return cache_root() / "meshes"


def _is_visual(geom: ET.Element) -> bool:
    return geom.get("contype") == "0" and geom.get("conaffinity") == "0"


def decimate_mesh_file(src: Path, max_faces: int, out_dir: Path) -> Path:
    """Path of a copy of mesh `src` with at most ~`max_faces` triangles (cached by content)."""
    import fast_simplification
    import trimesh

    stat = src.stat()
    key = hashlib.sha1(f"v4:{src.resolve()}:{stat.st_size}:{stat.st_mtime_ns}:{max_faces}".encode()).hexdigest()[:16]
    out = out_dir / f"{src.stem}-{key}.stl"
    if out.exists():
        return out
    loaded = trimesh.load(src, force="mesh", process=False)
    # Geometry only: vertices split by normals/UVs would make the decimation tear holes.
    mesh = trimesh.Trimesh(np.asarray(loaded.vertices), np.asarray(loaded.faces), process=False)
    mesh.merge_vertices(digits_vertex=6)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) > max_faces:
        mesh = _drop_small_parts(mesh, min_extent=0.05)
    points, faces = np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int64)
    for _ in range(3):  # one pass stops early on meshes with many boundaries
        if len(faces) <= 1.2 * max_faces:
            break
        points, faces = fast_simplification.simplify(points, faces, target_count=max_faces, agg=9)
    if len(faces) > 1.5 * max_faces:  # boundaries QEM keeps: fall back to vertex clustering
        points, faces = cluster_vertices(points, faces, max_faces)
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=".stl", dir=out_dir)
    os.close(fd)
    trimesh.Trimesh(points, faces, process=False).export(tmp)
    os.replace(tmp, out)
    return out


def cluster_vertices(points: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Vertex-clustering decimation: merge vertices per grid cell, coarsening the grid until
    at most ~`max_faces` non-degenerate triangles remain."""
    size = float(np.max(points.max(0) - points.min(0))) or 1.0
    cell = size / 200
    best = (points, faces)
    for _ in range(12):
        keys = np.floor((points - points.min(0)) / cell).astype(np.int64)
        _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
        inverse = inverse.reshape(-1)
        centres = np.zeros((len(counts), 3))
        np.add.at(centres, inverse, points)
        centres /= counts[:, None]
        f = inverse[faces]
        f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
        f = np.unique(f, axis=0)
        best = (centres, f)
        if len(f) <= max_faces:
            break
        cell *= 1.4
    return best


def _drop_small_parts(mesh, min_extent: float):
    """Drop connected parts (bolts, screws) smaller than `min_extent` of the mesh's size."""
    parts = mesh.split(only_watertight=False)
    if len(parts) <= 1:
        return mesh
    size = float(np.linalg.norm(mesh.extents))
    keep = [p for p in parts if float(np.linalg.norm(p.extents)) >= min_extent * size]
    if not keep:
        return mesh
    import trimesh

    return trimesh.util.concatenate(keep)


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
