"""regolith in Python: navigation-camera frames of small bodies, with exact truth, on demand.

``Simulator`` builds the body once and renders any pose in memory, equal byte for byte to
what ``regolith render`` writes for the same scenario and row; ``Frame`` holds the image (the
PNG's DN), the radiance, the truth arrays and the frames.csv row. ``Client`` talks to a
``regolith serve`` server. Errors: ``InputError`` (a ``ValueError``: a bad input, with the
command line's message) and ``RegolithError`` (a ``RuntimeError``: anything else).
See docs/closed-loop.md.
"""

from ._regolith import Frame, InputError, RegolithError, Simulator
from .client import Client, ServerError

__all__ = ["Client", "Frame", "InputError", "RegolithError", "ServerError", "Simulator"]
