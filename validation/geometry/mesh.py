"""A shape model's triangles (km, body frame) for the quick projections of
realframes/quickview.py (acquire's search), as the renderer loads them: `regolith body` writes
the loaded mesh as numpy arrays (body_vertices_km.npy, body_faces.npy), so that the model file
has one reader, src/geometry/load. `decimated`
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
    """The model as regolith loads it (welded, oriented; no family): `regolith body` writes it as
    .npy arrays, so there is one model reader, the renderer's."""
    import subprocess
    import tempfile

    from ..renderer import find_binary
    path = Path(path)
    if not path.is_file():
        raise BadMesh(f"{path}: no such file")
    binary = find_binary()
    if binary is None:
        raise BadMesh("regolith binary not found ($REGOLITH_BIN, target/release/regolith, PATH)")
    with tempfile.TemporaryDirectory(prefix="regolith-mesh-") as tmp:
        done = subprocess.run([str(binary), "body", "--model", str(path.resolve()), "--family", "none",
                               "--out", tmp, "--force"], capture_output=True, text=True)
        if done.returncode != 0:
            raise BadMesh(f"{path}: {done.stderr.strip().splitlines()[-1] if done.stderr.strip() else 'regolith body failed'}")
        vertices = np.load(Path(tmp) / "body_vertices_km.npy")
        faces = np.load(Path(tmp) / "body_faces.npy").astype(np.int64)
    return Mesh(vertices, faces)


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
