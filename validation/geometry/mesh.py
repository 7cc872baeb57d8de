"""A shape model's triangles, as the suite reads them: binary little-endian or ASCII PLY
(`float x, y, z`; faces `list uchar int`) and Wavefront OBJ (v / f lines), km, body frame.

The renderer has its own loader (src/geometry/load); this one is for the quick projections of
realframes/quickview.py (acquire's search), which need only vertices and faces. `decimated`
clusters vertices on a grid (Rossignac-Borrel): a coarse copy whose silhouette at a few hundred
pixels is the model's to a fraction of a pixel, at a tenth of the triangles.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np


class BadMesh(Exception):
    """The model cannot be read (exit 2): the message names the file and what was expected."""


@dataclass
class Mesh:
    vertices_km: np.ndarray     # (n, 3) float, body frame, km
    faces: np.ndarray           # (m, 3) int, counter-clockwise seen from outside

    @property
    def radius_km(self) -> float:
        """The bounding radius about the body-frame origin, km."""
        return float(np.linalg.norm(self.vertices_km, axis=1).max())


def read_mesh(path) -> Mesh:
    path = Path(path)
    if not path.is_file():
        raise BadMesh(f"{path}: no such file")
    data = path.read_bytes()
    if data.startswith(b"ply"):
        mesh = _read_ply(path, data)
    elif path.suffix.lower() == ".obj":
        mesh = _read_obj(path, data)
    else:
        raise BadMesh(f"{path}: expected a PLY (starting 'ply') or a Wavefront .obj file")
    if len(mesh.faces) == 0 or mesh.faces.min() < 0 or mesh.faces.max() >= len(mesh.vertices_km):
        raise BadMesh(f"{path}: no faces, or a face index outside the {len(mesh.vertices_km)} vertices")
    return mesh


def _read_ply(path: Path, data: bytes) -> Mesh:
    end = data.find(b"end_header\n")
    if end < 0:
        raise BadMesh(f"{path}: PLY header without end_header")
    header = data[:end].decode("ascii", "replace").splitlines()
    body = end + len(b"end_header\n")
    fmt = next((ln.split()[1] for ln in header if ln.startswith("format")), "")
    counts = {ln.split()[1]: int(ln.split()[2]) for ln in header if ln.startswith("element")}
    nv, nf = counts.get("vertex", 0), counts.get("face", 0)
    vprops = []
    in_vertex = False
    for ln in header:
        if ln.startswith("element"):
            in_vertex = ln.split()[1] == "vertex"
        elif ln.startswith("property") and in_vertex:
            vprops.append(ln.split()[1:])
    if fmt == "ascii":
        lines = data[body:].decode("ascii", "replace").split("\n")
        v = np.array([[float(x) for x in lines[i].split()[:3]] for i in range(nv)])
        f = np.array([[int(x) for x in lines[nv + i].split()[1:4]] for i in range(nf)])
        return Mesh(v, f)
    if fmt != "binary_little_endian" or any(p[0] != "float" for p in vprops) or vprops[:3] != [
            ["float", "x"], ["float", "y"], ["float", "z"]]:
        raise BadMesh(f"{path}: expected a PLY with float x, y, z vertices (ascii or binary_little_endian)")
    stride = 4 * len(vprops)
    need = body + nv * stride + nf * 13
    if len(data) < need:
        raise BadMesh(f"{path}: truncated ({len(data)} bytes, the header promises {need})")
    v = np.frombuffer(data, "<f4", nv * len(vprops), body).reshape(nv, len(vprops))[:, :3].astype(float)
    faces = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<i4", 3)]), nf, body + nv * stride)
    if (faces["n"] != 3).any():
        raise BadMesh(f"{path}: expected triangles (faces `list uchar int` of 3)")
    return Mesh(v, faces["i"].astype(np.int64))


def _read_obj(path: Path, data: bytes) -> Mesh:
    v, f = [], []
    for ln in data.decode("ascii", "replace").splitlines():
        parts = ln.split()
        if not parts:
            continue
        if parts[0] == "v":
            v.append([float(x) for x in parts[1:4]])
        elif parts[0] == "f":
            idx = [int(p.split("/")[0]) for p in parts[1:]]
            idx = [i - 1 if i > 0 else len(v) + i for i in idx]
            f.extend([idx[0], idx[j], idx[j + 1]] for j in range(1, len(idx) - 1))
    return Mesh(np.array(v, float).reshape(-1, 3), np.array(f, np.int64).reshape(-1, 3))


def decimated(mesh: Mesh, cells_across: int) -> Mesh:
    """Vertices merged per cell of a grid `cells_across` cells over the bounding box (their mean),
    faces re-indexed, the ones that collapse dropped."""
    v = mesh.vertices_km
    lo, hi = v.min(0), v.max(0)
    cell = float((hi - lo).max()) / cells_across
    key = np.floor((v - lo) / cell).astype(np.int64)
    _, inverse = np.unique(key, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    n = inverse.max() + 1
    merged = np.zeros((n, 3))
    np.add.at(merged, inverse, v)
    merged /= np.bincount(inverse, minlength=n)[:, None]
    f = inverse[mesh.faces]
    keep = (f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])
    return Mesh(merged, f[keep])
