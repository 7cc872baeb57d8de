"""A closed pointing loop: the camera centres the body from its own centroid estimate.

Each step asks regolith for the frame the loop's own attitude sees (``Simulator.render`` with
``q_cam``), estimates the body's centroid in it (the brightness-weighted mean of the lit
pixels), and turns the camera part of the way towards it; meanwhile the spacecraft moves along
an orbit, so the loop has to keep up. The attitudes, and so every frame, depend on the
algorithm. The truth is frames.csv's ``com_u, com_v`` (the body centre's projection) in each
frame's meta: the plot shows the estimate against it, and the pointing error. (A centroid
sits sunward of the centre by a phase-dependent offset: the loop centres the lit part.)

    python3 examples/closed_loop.py --frames 40 --out closed_loop.png
"""
import argparse

import numpy as np
from scipy.spatial.transform import Rotation

import regolith


def look_at(cam_w_km, up=(0.0, 0.0, 1.0)):
    """cam_from_w (rows x, y, z) of a camera at cam_w_km looking at the origin, OpenCV axes."""
    z = -np.asarray(cam_w_km, float) / np.linalg.norm(cam_w_km)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    return np.vstack([x, np.cross(z, x), z])


def wxyz(matrix):
    return list(Rotation.from_matrix(matrix).as_quat(scalar_first=True))


def centroid(image):
    """Brightness-weighted centroid of the pixels above 5 % of the peak, (u, v) px; None: none."""
    w = image.astype(float)
    w[w < 0.05 * w.max()] = 0.0
    if w.sum() == 0:
        return None
    v, u = np.indices(w.shape)
    return float((w * u).sum() / w.sum()), float((w * v).sum() / w.sum())


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=40)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--gain", type=float, default=0.6, help="share of the estimated error corrected per step")
    ap.add_argument("--out", default="closed_loop.png")
    a = ap.parse_args()
    sim = regolith.Simulator(set=[f"camera.width={a.size}", f"camera.height={a.size}",
                                  "render.quality=preview"], threads=2)
    k = sim.scenario["camera"]
    fx = a.size / 2 / np.tan(np.radians(k["fov_deg"]) / 2)
    c = (a.size - 1) / 2
    sun = [1.0e8, -1.0e8, 2.0e7]
    cam_from_w = Rotation.from_euler("xy", [6, -8], degrees=True).as_matrix() @ look_at([0, -3.5, 0])
    rows = []
    for i in range(a.frames):
        angle = 0.02 * i  # the orbit: 0.02 rad per frame at 3.5 km
        cam = [3.5 * np.sin(angle), -3.5 * np.cos(angle), 0.3 * np.sin(3 * angle)]
        f = sim.render(cam, sun, q_cam=wxyz(cam_from_w), frame=i, truth=[])
        est = centroid(f.image)
        truth = (f.meta["com_u"], f.meta["com_v"])
        rows.append((i, *(est or (np.nan, np.nan)), *truth))
        if est is None:
            continue
        # Turn the camera part of the way towards the estimate: A maps the centroid's ray onto +z.
        r = np.array([(est[0] - c) / fx, (est[1] - c) / fx, 1.0])
        r /= np.linalg.norm(r)
        axis = np.cross(r, [0, 0, 1.0])
        if np.linalg.norm(axis) > 0:
            angle_err = np.arcsin(np.linalg.norm(axis))
            A = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle_err * a.gain).as_matrix()
            cam_from_w = A @ cam_from_w
    rows = np.array(rows)
    err_est = np.hypot(rows[:, 1] - c, rows[:, 2] - c)
    err_true = np.hypot(rows[:, 3] - c, rows[:, 4] - c)
    print(f"pointing error (body centre from the image centre): first {err_true[0]:.1f} px, "
          f"last {err_true[-1]:.1f} px; estimate - truth at the end {err_est[-1] - err_true[-1]:+.1f} px")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    ax[0].plot(rows[:, 1], rows[:, 2], "o-", ms=3, label="centroid estimate")
    ax[0].plot(rows[:, 3], rows[:, 4], "s-", ms=3, label="truth (com_u, com_v)")
    ax[0].plot([c], [c], "k+", ms=12, label="image centre")
    ax[0].invert_yaxis()
    ax[0].set(xlabel="u, px", ylabel="v, px", title="Where the body is in each frame")
    ax[0].legend()
    ax[1].plot(rows[:, 0], err_true, label="truth: centre to image centre")
    ax[1].plot(rows[:, 0], err_est, label="estimate: centroid to image centre")
    ax[1].set(xlabel="frame", ylabel="px", title="Pointing error")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
