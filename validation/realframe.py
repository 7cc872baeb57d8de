"""Reading a real spacecraft frame into the renderer's pixel convention.

Returned images are float64 [v, u] with (u, v) = (column, row), the centre of the top-left pixel
at (0, 0) and v growing downwards, as regolith's images and the OpenCV camera frame (x right,
y down) have them. Formats:
- FITS (.fit, .fits, .fts; astropy.io.fits): the primary HDU's image, BSCALE/BZERO applied. The
  FITS standard stores the bottom row first (pixel (1, 1) at the lower left as displayed), so the
  rows are reversed to give a top-down raster; where the header has a celestial WCS (CD or
  CDELT/PC) its parity is checked: a mirror-image WCS (det CD > 0 with RA---/DEC-- axes, i.e. the
  sky seen with east to the right when north is up) is kept as stored and said so.
- PDS3 (.img with an attached label, or a detached .lbl pointing at the data, ^IMAGE): LINES,
  LINE_SAMPLES, SAMPLE_TYPE, SAMPLE_BITS, SCALING_FACTOR/OFFSET; lines run top-down (PDS3's
  default LINE_DISPLAY_DIRECTION = DOWN; UP is honoured, as is SAMPLE_DISPLAY_DIRECTION = LEFT).
  A detached label whose ^IMAGE (or ^FITS...) points to a FITS file reads that file.
- PNG/TIFF/EXR (cv2.imread, IMREAD_UNCHANGED): top-down as stored; colour is turned into grey.
  A `real.csv` beside it (written by `regolith import --image-out`: the frame already in the
  render's orientation and size) gives its unit and, for the 16-bit PNG, the linear mapping
  value = png_offset + png_scale x PNG value back to the product's own values.
`orientation` overrides all that: "as-stored", "flip-rows", "flip-columns" or "rotate-180".

`unit` is "I/F" where the product says so (FITS BUNIT 'I/F', a PDS3 label's I/F unit, or
`--real-unit`), else "DN".
"""
from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("OPENCV_IO_ENABLE_OPENEXR", "1")  # before cv2 is imported

import cv2  # noqa: E402
import numpy as np  # noqa: E402

ORIENTATIONS = ("auto", "as-stored", "flip-rows", "flip-columns", "rotate-180")


class BadRealFrame(Exception):
    """The real frame cannot be read (the CLI exits with status 2); the message names the file
    and, where there is one, the keyword."""


@dataclass
class RealFrame:
    path: Path
    image: np.ndarray              # float64 [v, u], top-down
    unit: str                      # "I/F" or "DN"
    orientation: str               # what was done to the stored raster
    notes: list[str] = field(default_factory=list)
    header: dict = field(default_factory=dict)


def _orient(a: np.ndarray, how: str) -> np.ndarray:
    if how == "flip-rows":
        return a[::-1, :]
    if how == "flip-columns":
        return a[:, ::-1]
    if how == "rotate-180":
        return a[::-1, ::-1]
    return a


def read(path, orientation: str = "auto", unit: str | None = None) -> RealFrame:
    path = Path(path)
    if orientation not in ORIENTATIONS:
        raise BadRealFrame(f"orientation {orientation!r}: expected one of {', '.join(ORIENTATIONS)}")
    if not path.is_file():
        raise BadRealFrame(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix in (".fit", ".fits", ".fts"):
        frame = _read_fits(path)
    elif suffix in (".img", ".lbl"):
        frame = _read_pds3(path)
    elif suffix in (".png", ".tif", ".tiff", ".pgm", ".exr"):
        frame = _read_raster(path)
    else:
        raise BadRealFrame(f"{path}: unknown format {suffix!r} (FITS, PDS3 .img/.lbl, PNG or TIFF)")
    if orientation != "auto":
        stored = _orient(frame.image, {"flip-rows": "flip-rows", "flip-columns": "flip-columns",
                                       "rotate-180": "rotate-180"}.get(frame.orientation, "as-stored"))
        frame.image = _orient(stored, orientation)
        frame.orientation = orientation
        frame.notes.append(f"orientation {orientation} (given)")
    if unit:
        frame.unit = unit
    frame.image = np.ascontiguousarray(frame.image, dtype=np.float64)
    if not np.isfinite(frame.image).any():
        raise BadRealFrame(f"{path}: no finite pixel")
    return frame


def _read_fits(path: Path) -> RealFrame:
    from astropy.io import fits
    import warnings
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trailing bytes after the last HDU: common in archives
            with fits.open(path, memmap=False) as hdul:
                hdu = next((h for h in hdul if h.data is not None and getattr(h.data, "ndim", 0) == 2), None)
                if hdu is None:
                    raise BadRealFrame(f"{path}: no 2-D image in any HDU (NAXIS)")
                data = np.asarray(hdu.data, dtype=np.float64)
                header = {k: hdu.header[k] for k in hdu.header if k}
    except (OSError, ValueError) as e:
        raise BadRealFrame(f"{path}: not a readable FITS file ({e})") from e
    notes = []
    how = "flip-rows"
    cd = _fits_cd(header)
    if cd is not None and str(header.get("CTYPE1", "")).startswith("RA") and np.linalg.det(cd) > 0:
        how = "as-stored"
        notes.append("FITS WCS has mirror parity (det CD > 0): rows kept as stored")
    else:
        notes.append("FITS rows reversed (the standard stores the bottom row first)")
    unit = "I/F" if str(header.get("BUNIT", "")).strip().upper().replace(" ", "") in ("I/F", "IOF") else "DN"
    return RealFrame(path, _orient(data, how), unit, how, notes, header)


def _fits_cd(h: dict) -> np.ndarray | None:
    if all(k in h for k in ("CD1_1", "CD1_2", "CD2_1", "CD2_2")):
        return np.array([[h["CD1_1"], h["CD1_2"]], [h["CD2_1"], h["CD2_2"]]], float)
    if "CDELT1" in h and "CDELT2" in h:
        pc = np.array([[h.get("PC1_1", 1.0), h.get("PC1_2", 0.0)], [h.get("PC2_1", 0.0), h.get("PC2_2", 1.0)]])
        return np.diag([h["CDELT1"], h["CDELT2"]]) @ pc
    return None


_PDS_TYPES = {
    ("MSB_INTEGER", 8): ">i1", ("MSB_INTEGER", 16): ">i2", ("MSB_INTEGER", 32): ">i4",
    ("LSB_INTEGER", 8): "<i1", ("LSB_INTEGER", 16): "<i2", ("LSB_INTEGER", 32): "<i4",
    ("MSB_UNSIGNED_INTEGER", 8): "u1", ("MSB_UNSIGNED_INTEGER", 16): ">u2", ("MSB_UNSIGNED_INTEGER", 32): ">u4",
    ("LSB_UNSIGNED_INTEGER", 8): "u1", ("LSB_UNSIGNED_INTEGER", 16): "<u2", ("LSB_UNSIGNED_INTEGER", 32): "<u4",
    ("UNSIGNED_INTEGER", 8): "u1", ("INTEGER", 16): ">i2", ("UNSIGNED_INTEGER", 16): ">u2",
    ("IEEE_REAL", 32): ">f4", ("IEEE_REAL", 64): ">f8", ("PC_REAL", 32): "<f4", ("PC_REAL", 64): "<f8",
    ("REAL", 32): ">f4", ("FLOAT", 32): ">f4",
}


def _pds3_label(text: str) -> tuple[dict, dict]:
    """(top-level keywords, IMAGE object keywords) of a PDS3 label, values as strings. Only
    what an image needs; the full ODL grammar is the importer's (regolith import)."""
    top, image = {}, {}
    stack: list[str] = []
    for raw in text.splitlines():
        line = raw.split("/*")[0].strip()
        if line == "END":
            break
        m = re.match(r"^(\^?[A-Z0-9_:]+)\s*=\s*(.*)$", line)
        if not m:
            continue
        key, value = m.group(1), m.group(2).strip().strip('"')
        if key == "OBJECT":
            stack.append(value)
            continue
        if key == "END_OBJECT":
            if stack:
                stack.pop()
            continue
        if not stack:
            top[key] = value
        elif stack[-1].endswith("IMAGE") and len(stack) == 1:
            image[key] = value
    return top, image


def _read_pds3(path: Path) -> RealFrame:
    raw = path.read_bytes()
    end = re.search(rb"\r?\nEND\s*\r?\n", raw)
    if end is None:
        raise BadRealFrame(f"{path}: not a PDS3 label (no END line)")
    top, image = _pds3_label(raw[: end.end()].decode("latin-1"))
    pointer = top.get("^IMAGE")
    if pointer is None:
        fits_ptr = next((v for k, v in top.items() if k.startswith("^") and ".FIT" in v.upper()), None)
        if fits_ptr:
            name = re.findall(r'[\w.\-]+\.fits?', fits_ptr, re.I)
            target = _sibling(path, name[0]) if name else None
            if target is None:
                raise BadRealFrame(f"{path}: ^ pointer {fits_ptr} names no file beside the label")
            frame = _read_fits(target)
            frame.notes.append(f"read through the PDS3 label {path.name}")
            return frame
        raise BadRealFrame(f"{path}: keyword ^IMAGE missing")
    for k in ("LINES", "LINE_SAMPLES", "SAMPLE_BITS", "SAMPLE_TYPE"):
        if k not in image:
            raise BadRealFrame(f"{path}: IMAGE keyword {k} missing")
    try:
        lines, samples, bits = int(image["LINES"]), int(image["LINE_SAMPLES"]), int(image["SAMPLE_BITS"])
    except ValueError as e:
        raise BadRealFrame(f"{path}: IMAGE LINES/LINE_SAMPLES/SAMPLE_BITS not integers ({e})") from e
    dtype = _PDS_TYPES.get((image["SAMPLE_TYPE"].upper(), bits))
    if dtype is None:
        raise BadRealFrame(f"{path}: SAMPLE_TYPE {image['SAMPLE_TYPE']} with SAMPLE_BITS {bits} not supported")
    record = int(re.sub(r"\D", "", top.get("RECORD_BYTES", "0")) or 0)
    data_path, offset = path, 0
    m = re.match(r'^\(?\s*"?([^",)]+?)"?\s*(?:,\s*(\d+)\s*(<BYTES>)?)?\s*\)?$', pointer)
    if m and not m.group(1).strip().isdigit():
        data_path = _sibling(path, m.group(1).strip())
        if data_path is None:
            raise BadRealFrame(f"{path}: ^IMAGE points to {m.group(1)}, not found beside the label")
        start = int(m.group(2)) if m.group(2) else 1
        offset = start - 1 if m.group(3) else (start - 1) * record
    else:
        num = re.match(r"^(\d+)\s*(<BYTES>)?", pointer)
        if num is None:
            raise BadRealFrame(f"{path}: ^IMAGE {pointer!r} not understood")
        start = int(num.group(1))
        offset = start - 1 if num.group(2) else (start - 1) * record
    blob = data_path.read_bytes()
    need = lines * samples * bits // 8
    if offset + need > len(blob):
        raise BadRealFrame(f"{data_path}: truncated: IMAGE needs {need} bytes from byte {offset}, "
                           f"the file has {len(blob)}")
    a = np.frombuffer(blob, dtype=np.dtype(dtype), count=lines * samples, offset=offset).reshape(lines, samples)
    a = a.astype(np.float64) * float(image.get("SCALING_FACTOR", 1.0)) + float(image.get("OFFSET", 0.0))
    how = "as-stored"
    if image.get("LINE_DISPLAY_DIRECTION", "DOWN").upper() == "UP":
        how = "flip-rows"
    if image.get("SAMPLE_DISPLAY_DIRECTION", "RIGHT").upper() == "LEFT":
        how = "rotate-180" if how == "flip-rows" else "flip-columns"
    unit_text = (image.get("UNIT", "") + top.get("UNIT", "")).upper()
    unit = "I/F" if "I/F" in unit_text or "IOF" in unit_text else "DN"
    return RealFrame(path, _orient(a, how), unit, how, [f"PDS3 IMAGE {lines} x {samples}, {dtype}"], top | image)


def _sibling(label: Path, name: str) -> Path | None:
    for cand in (label.parent / name, label.parent / name.lower(), label.parent / name.upper()):
        if cand.is_file():
            return cand
    low = name.lower()
    for p in label.parent.iterdir():
        if p.name.lower() == low:
            return p
    return None


def _read_raster(path: Path) -> RealFrame:
    im = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if im is None:
        raise BadRealFrame(f"{path}: not a readable image")
    notes = []
    if im.ndim == 3:
        im = cv2.cvtColor(im[..., :3], cv2.COLOR_BGR2GRAY) if im.shape[2] >= 3 else im[..., 0]
        notes.append("colour image: converted to grey")
    a = im.astype(np.float64)
    unit = "DN"
    index = path.parent / "real.csv"
    if index.is_file():
        with open(index, newline="") as f:
            for row in csv.DictReader(f):
                if path.name in (row.get("png"), row.get("exr")):
                    unit = "I/F" if row.get("unit", "").upper().replace(" ", "") in ("I/F", "IOF") else "DN"
                    if path.name == row.get("png"):
                        a = float(row.get("png_offset") or 0) + float(row.get("png_scale") or 1) * a
                    notes.append(f"{index.name}: exported by regolith import from {row.get('source', '?')} "
                                 f"(render orientation), unit {row.get('unit', '?')}")
                    break
    return RealFrame(path, a, unit, "as-stored", notes)


def resample_to(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """A real frame resampled to the render's size (area averaging when shrinking)."""
    h, w = image.shape
    if (w, h) == (width, height):
        return image
    interp = cv2.INTER_AREA if width < w else cv2.INTER_CUBIC
    return cv2.resize(image.astype(np.float32), (width, height), interpolation=interp).astype(np.float64)
