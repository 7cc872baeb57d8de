"""A client of ``regolith serve`` (the protocol of docs/closed-loop.md), on the standard
library and numpy only."""

import io
import json
import urllib.error
import urllib.request

import numpy as np


class ServerError(Exception):
    """A reply other than 200: ``status`` and the server's ``{"error": ...}`` message."""

    def __init__(self, status, message):
        super().__init__(f"{status}: {message}")
        self.status = status
        self.message = message


class Client:
    """``Client("http://127.0.0.1:8700")``: ``render(cam_km, sun_km, ...)`` posts a pose and
    returns ``{output: array}`` plus ``"meta"`` (frames.csv's row and the exposure) and the
    CSV outputs (``"limbs"``, ``"features"``, ``"stars"``) as text."""

    def __init__(self, url, timeout_s=60.0):
        self.url = url.rstrip("/")
        self.timeout_s = timeout_s

    def _open(self, request):
        try:
            with urllib.request.urlopen(request, timeout=self.timeout_s) as reply:
                return reply.read()
        except urllib.error.HTTPError as e:
            body = e.read()
            try:
                message = json.loads(body)["error"]
            except (ValueError, KeyError, TypeError):
                message = body.decode("utf-8", "replace")
            raise ServerError(e.code, message) from None

    def health(self):
        """The server's ``/health`` answer (a dict)."""
        return json.loads(self._open(self.url + "/health"))

    def scenario(self):
        """The server's ``/scenario``: the resolved scenario, the exposure, the image size."""
        return json.loads(self._open(self.url + "/scenario"))

    def render(self, cam_km, sun_km, q_cam=None, q_body=None, time=None, exposure_s=None, frame=None,
               outputs=("image", "depth")):
        """One frame from a pose (km, body frame unless ``q_body``; quaternions w, x, y, z)."""
        pose = {"cam_km": [float(v) for v in cam_km], "sun_km": [float(v) for v in sun_km],
                "outputs": list(outputs)}
        for key, value in (("q_cam", q_cam), ("q_body", q_body), ("time", time),
                           ("exposure_s", exposure_s), ("frame", frame)):
            if value is not None:
                pose[key] = [float(v) for v in value] if key.startswith("q_") else value
        return self.post(pose)

    def post(self, pose):
        """POST /render with a dict as JSON; the reply's arrays by name."""
        request = urllib.request.Request(self.url + "/render", data=json.dumps(pose).encode(),
                                         headers={"Content-Type": "application/json"})
        return unpack(self._open(request))


def unpack(body):
    """An ``.npz`` reply as ``{name: array}``, ``"meta"`` a dict, CSV entries as text."""
    out = {}
    with np.load(io.BytesIO(body)) as z:
        for name in z.files:
            if name == "meta.json":
                out["meta"] = json.loads(z[name])
            elif name.endswith(".csv"):
                out[name[:-4]] = z[name].decode()
            else:
                out[name] = z[name]
    return out
