"""regolith's validation suite: centroids and limbs extracted with OpenCV, scored against the
renderer's ground truth (frames.csv, limbs/NNNNNN.csv).

Modules, in pipeline order:
    io.py          the render folder: frames.csv, manifest.json, images, masks, limb truth
    pose.py        quaternions, poses, projection, the image-plane Sun direction
    centroid.py    centre of brightness (Otsu, nearest component, moments)
    photometry.py  the laws: shapes for the phase tables, the scene's own law (Hapke too) for limbs
    phase.py       CoB phase offset k(law, phase) of a sphere, by integration
    rendered.py    the rendered correction: regolith renders the model at the predicted pose
    zernike.py     Zernike-moment sub-pixel edges (Ghosal & Mehrotra; Christian 2017 ramp)
    profile.py     photometric limb-profile fit (the edge position from a model of its pixels)
    limb.py        lit-limb scan lines, refinement, ellipse fits
    outline.py     the true outline as segments; signed distances to it
    score.py       per-frame scoring; report.py, plots.py: the outputs; cli.py: the command
    limbgrid.py    the lit-limb bias over law x bit depth x radius x phase (python3 -m validation limbgrid)

Frames and units: image (u, v) = (column, row) px with the centre of the top-left pixel at
(0, 0); camera frame OpenCV (x right, y down, z boresight); km; quaternions scalar first.
"""
