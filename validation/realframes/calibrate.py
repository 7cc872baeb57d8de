"""`python3 -m validation calibrate REAL... DIR`: fit a body's procedural detail and photometry to
the texture of real frames seen from DIR's view(s).

DIR is a render folder of the real frames' views (`regolith import ... --image-out` then
`regolith render VIEW.toml --model M --family F`), its frames paired with REAL... as compare
pairs them. A candidate is DIR's own scenario with some keys changed: regolith renders DIR's rows
with it into a scratch folder, and compare's evaluation (registration, region, the noise-matched
texture statistics, keypoint densities) scores each pair. The statistics and the goals their
misfit is measured against (docs/real-images.md, "Calibrate"):

    PSD slope                  render - real, in units of 0.25
    high-frequency power       log(real / render share) in units of log 1.4
    histogram W1               in units of 0.2 real sigmas
    shadow fraction            render - real, in units of 0.03 (the segmentation rule's dark
                               pixels of the body on both images)
    keypoint density (ORB)     log(render / real) in units of log 1.25
    boulder counts             RMS over the bins the real frame resolves of log(render / real)
                               count density, in units of log 1.5 (boulders.py; not a goal of
                               its own: Poisson counts of 5 to 50 pieces scatter by 15-45 %)

The loss is the mean over the fitted parts of the sum of those squared, plus a guard: NCC more
than 0.01 below the starting scenario's costs as much as a missed goal per 0.01. The search is
coordinate-wise over each parameter's range (in log where the parameter is a scale): a grid of
five values, then golden-section steps about the best, for `--sweeps` sweeps, within
`--max-renders`. Renders are deterministic (the scenario's seed), so the loss is too.

The real side of every statistic is measured on pixels fixed once, by the starting scenario's
evaluation (RealPixels: the real rule's silhouette within the overlap, the registered true
silhouette and the real frame's dark pixels in it, the column splitting the body in halves), so
that the target does not move with a candidate's registration.

Cross-validation: the fit uses some parts of the data and is scored on the others. With several
pairs, the first `--fit-frames` pairs (default all but the last) are fitted and the rest scored;
with one pair, the body's left half (columns left of its centre) is fitted and its right half
scored. Both are reported.

Writes DIR/calibrate/: scenario.toml (a complete scenario: DIR's resolved scenario with the
fitted keys), report.csv (`frame`, `part` fit|score, `statistic`, `real`, `before`, `after`),
params.csv (each parameter's start and fitted value), trials.csv (every candidate's keys and
loss), summary.md.
"""
from __future__ import annotations

import copy
import json
import math
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..render_folder import Render
from ..renderer import find_binary, resolve_model, run_render, trajectory_row
from . import boulders, reader, similarity
from .compare import CompareOptions, compare_frame, pairs_of
from .trial import RenderFailed

GOALS = {  # statistic: (how the misfit is measured, its unit)
    "psd_slope": ("difference", 0.25),
    "hf_power_share": ("log_ratio", math.log(1.4)),
    "hist_w1_sigma": ("value", 0.2),
    "shadow_fraction": ("difference", 0.03),
    "keypoint_density": ("log_ratio", math.log(1.25)),
    "boulder_density": ("log_ratio", math.log(1.5)),
}
NCC_GUARD = 0.01


class CalibrationError(Exception):
    """Bad input (exit 2); a failed render is trial.RenderFailed (exit 1)."""


@dataclass
class Parameter:
    """One fitted scenario key over [low, high], searched in log when `log`."""
    key: str
    low: float
    high: float
    log: bool = False
    integer: bool = False
    # (key, value): a parameter with no effect while `key` is 0 (the albedo field's correlation
    # length while its sigma is 0) is searched with `key` at `value` in that case.
    needs: tuple[str, float] | None = None

    @classmethod
    def parse(cls, text: str) -> "Parameter":
        """KEY=LOW:HIGH[:log][:int]."""
        try:
            key, rng = text.split("=", 1)
            parts = rng.split(":")
            low, high = float(parts[0]), float(parts[1])
            flags = set(parts[2:])
        except (ValueError, IndexError):
            raise CalibrationError(f"--param {text!r}: expected KEY=LOW:HIGH[:log][:int]") from None
        if not key or not high > low or (("log" in flags) and low <= 0) or flags - {"log", "int"}:
            raise CalibrationError(f"--param {text!r}: expected KEY=LOW:HIGH[:log][:int] with LOW < HIGH "
                                   "(LOW > 0 for log)")
        return cls(key.strip(), low, high, "log" in flags, "int" in flags)

    def value(self, t: float) -> float | int:
        """The value at t in [0, 1] along the (log) range."""
        t = min(max(t, 0.0), 1.0)
        v = math.exp(math.log(self.low) + t * math.log(self.high / self.low)) if self.log else \
            self.low + t * (self.high - self.low)
        return int(round(v)) if self.integer else v

    def position(self, value: float) -> float:
        """t of a value (clamped to the range)."""
        if self.log:
            return min(max(math.log(max(value, 1e-300) / self.low) / math.log(self.high / self.low), 0.0), 1.0)
        return min(max((value - self.low) / (self.high - self.low), 0.0), 1.0)


def default_parameters(scenario: dict) -> list[Parameter]:
    """The parameters fitted when no --param is given: the family's detail, the law's roughness
    and the camera's blur, most influential first (the coordinate search takes them in this
    order: boulder density, PSF, albedo sigma, relief, Hapke roughness, albedo correlation
    length, boulder slope, craters).

    - boulders (distribution "density"): `density_km2` over a tenth to ten times the preset's
      (the literature's global counts vary by that much between regions), `power_law_slope` 2-4;
    - `albedo.sigma` 0.02-0.6 (ln-factor spread: from near uniform to Bennu's 0.4-ish mottling)
      and `albedo.correlation_length` 0.003-0.3 of the bounding radius;
    - `roughness.amplitude` 0.0005-0.02 of the bounding radius (the relief under the model's
      resolution);
    - craters with an absolute population: `density_km2` over a tenth to ten times;
    - Hapke: `theta_bar_deg` 5-45 (the law's unresolved roughness). Lommel-Seeliger and Lambert
      have no shape parameter that the brightness fit does not absorb;
    - `optics.psf_sigma_px` 0.25-2 px: a real camera's blur, which a render without a PSF lacks
      (its high frequencies would otherwise be fitted by the body's detail).
    The correlation length is searched with the albedo sigma at 0.2 while that is 0 (else it
    has no effect, and a coordinate search would never leave sigma 0).
    A family "none" has no detail to fit: CalibrationError.
    """
    body = scenario.get("body", {})
    family = body.get("family", "none")
    if family in ("", "none"):
        raise CalibrationError("no parameter to fit: DIR was rendered with no family (body.family = \"none\"): "
                               "render it with --family, or give --param KEY=LOW:HIGH[:log]")
    params = []
    boulders_cfg = body.get("boulders", {})
    density = boulders_cfg.get("density_km2") or 0.0
    if boulders_cfg.get("distribution") == "density" and density > 0:
        params.append(Parameter("body.boulders.density_km2", density / 10, density * 10, log=True))
    params.append(Parameter("optics.psf_sigma_px", 0.25, 2.0, log=True))
    params.append(Parameter("body.albedo.sigma", 0.02, 0.6, log=True))
    params.append(Parameter("body.roughness.amplitude", 0.0005, 0.02, log=True))
    if scenario.get("photometry", {}).get("law") == "hapke":
        params.append(Parameter("photometry.theta_bar_deg", 5.0, 45.0))
    params.append(Parameter("body.albedo.correlation_length", 0.003, 0.3, log=True,
                            needs=("body.albedo.sigma", 0.2)))
    if boulders_cfg.get("distribution") == "density" and density > 0:
        params.append(Parameter("body.boulders.power_law_slope", 2.0, 4.0))
    for population in ("small", "large"):
        d = (body.get("craters", {}).get(population, {}) or {}).get("density_km2") or 0.0
        if d > 0:
            params.append(Parameter(f"body.craters.{population}.density_km2", d / 10, d * 10, log=True))
    return params


def get_key(scenario: dict, key: str):
    node = scenario
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def set_key(scenario: dict, key: str, value) -> None:
    """Sets a scalar key; a key holding a [min, max] range (a boulder class's count) gets
    [value, value]."""
    parts = key.split(".")
    node = scenario
    for part in parts[:-1]:
        node = node.setdefault(part, {})
    node[parts[-1]] = [value, value] if isinstance(node.get(parts[-1]), list) else value


def start_value(scenario: dict, key: str) -> float:
    """The key's value where the search starts: a number, or the low end of a [min, max] range."""
    v = get_key(scenario, key)
    if isinstance(v, list) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v):
        v = v[0]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise CalibrationError(f"--param {key}: holds {v!r}, not a number (or a [min, max] range)")
    return float(v)


# --- the statistics of one candidate ------------------------------------------------------------
@dataclass
class RealPixels:
    """The real frame's side of a pair, fixed once (from the starting candidate's evaluation) so
    that every candidate is measured against the same real pixels: the texture region (the real
    rule's silhouette within the overlap), the body (the registered true silhouette) and the real
    frame's dark pixels in it, and the column splitting the body into its halves. Without this
    the target would move with each candidate's registration (the rule's silhouette follows the
    overlap's edge where shadows reach it)."""
    region: np.ndarray
    body: np.ndarray
    real_dark: np.ndarray
    middle: int

    @classmethod
    def of(cls, comparison) -> "RealPixels":
        ev = comparison.evaluation
        cols = np.nonzero(ev.body.any(axis=0))[0]
        middle = int((cols.min() + cols.max()) // 2) if cols.size else ev.body.shape[1] // 2
        return cls(ev.region & ev.seg_real.silhouette, ev.body.copy(), ev.real_dark.copy(), middle)

    def part(self, name: str) -> np.ndarray:
        u = np.arange(self.body.shape[1])[None, :]
        mask = {"all": np.ones(self.body.shape[1], bool)[None, :], "left": u <= self.middle,
                "right": u > self.middle}[name]
        return np.broadcast_to(mask, self.body.shape)


def part_statistics(comparison, pixels: RealPixels, part: str) -> dict:
    """The calibrated statistics (and NCC) of one comparison over `part` ("all", "left",
    "right") of the fixed real pixels, cut to this candidate's overlap."""
    ev = comparison.evaluation
    half = pixels.part(part)
    region = pixels.region & ev.valid & half
    tex = similarity.texture(comparison.real, ev.fitted, region)
    body = pixels.body & ev.valid & half
    n = max(int(body.sum()), 1)
    real_dark = pixels.real_dark & body
    # The rule on both images: a real frame has no shadow truth, so like with like.
    render_dark = body & (ev.render_warped < ev.seg_render.shadow_threshold)
    stats = {
        "psd_slope_real": tex.get("psd_slope_real"), "psd_slope_render": tex.get("psd_slope_render"),
        "hf_power_ratio": tex.get("hf_power_ratio"), "hist_w1_sigma": tex.get("hist_w1_sigma"),
        "shadow_fraction_real": float(real_dark.sum() / n), "shadow_fraction_render": float(render_dark.sum() / n),
        "keypoint_density_real": tex.get("keypoint_density_real"),
        "keypoint_density_render": tex.get("keypoint_density_render"),
        "ncc": similarity.ncc(comparison.real, ev.render_warped, pixels.region & ev.valid),
        "shift_px": float(np.hypot(ev.registration.shift_u_px, ev.registration.shift_v_px)),
        "body_px": float(n),
    }
    stats.update(boulders.densities(real_dark, render_dark, body))
    return {k: (float(v) if v is not None else float("nan")) for k, v in stats.items()}


def misfits(stats: dict) -> dict:
    """Each goal's misfit in its unit (GOALS)."""
    def log_ratio(a, b):
        return math.log(a / b) if a > 0 and b > 0 else float("nan")
    return {
        "psd_slope": (stats["psd_slope_render"] - stats["psd_slope_real"]) / GOALS["psd_slope"][1],
        "hf_power_share": log_ratio(stats["hf_power_ratio"], 1.0) / GOALS["hf_power_share"][1],
        "hist_w1_sigma": stats["hist_w1_sigma"] / GOALS["hist_w1_sigma"][1],
        "shadow_fraction": (stats["shadow_fraction_render"] - stats["shadow_fraction_real"]) / GOALS["shadow_fraction"][1],
        "keypoint_density": log_ratio(stats["keypoint_density_render"] + 0.1, stats["keypoint_density_real"] + 0.1)
        / GOALS["keypoint_density"][1],
        # None: the real frame resolves no boulders (nothing to fit, not a miss).
        "boulder_density": (None if not math.isfinite(b := boulders.misfit(stats, GOALS["boulder_density"][1]))
                            else b),
    }


def loss(parts: list[dict], ncc_floor: list[float]) -> float:
    """Mean over the parts of the squared misfits (a missing statistic counts as a missed goal,
    4; one that does not apply, None, counts nothing), plus the NCC guard."""
    total = 0.0
    for stats, floor in zip(parts, ncc_floor):
        for m in misfits(stats).values():
            if m is not None:
                total += m * m if math.isfinite(m) else 4.0
        shortfall = floor - stats["ncc"]
        if shortfall > 0:
            total += (shortfall / NCC_GUARD) ** 2
    return total / max(len(parts), 1)


# --- candidates ---------------------------------------------------------------------------------
@dataclass
class Calibration:
    render: Render
    reals: list[tuple[reader.RealFrame, int]]
    params: list[Parameter]
    scratch: Path
    spp: int | None = None
    threads: int | None = None
    fit_parts: list[tuple[int, str]] = field(default_factory=list)     # (pair index, "all"|"left"|"right")
    score_parts: list[tuple[int, str]] = field(default_factory=list)
    trials: list[dict] = field(default_factory=list)
    pixels: dict = field(default_factory=dict)   # pair index: RealPixels (given, or set by the first candidate)
    _cache: dict = field(default_factory=dict)

    def __post_init__(self):
        self.binary = find_binary()
        if self.binary is None:
            raise RenderFailed("regolith binary not found ($REGOLITH_BIN, target/release/regolith, PATH)")
        model, note = resolve_model(self.render)
        if model is None:
            raise CalibrationError(note)
        self.base = copy.deepcopy(self.render.scenario)
        if model:
            self.base.setdefault("model", {})["file"] = model
        self.base.setdefault("trajectory", {})["file"] = ""
        self.base.setdefault("output", {})["dir"] = "out"
        if self.spp:
            self.base.setdefault("render", {})["spp"] = int(self.spp)
        rows = [trajectory_row(f, self.render.pose(f), self.render.row(f).get("time"))
                for f in sorted({f for _, f in self.reals})]
        self.trajectory = self.scratch / "trajectory.csv"
        pd.DataFrame(rows).to_csv(self.trajectory, index=False, float_format="%.17g")

    def scenario(self, values: dict[str, float]) -> dict:
        scn = copy.deepcopy(self.base)
        for key, v in values.items():
            set_key(scn, key, v)
        return scn

    def evaluate(self, values: dict[str, float]) -> dict[tuple[int, str], dict]:
        """Statistics per (pair, part) of the candidate `values` (cached by value)."""
        key = json.dumps(values, sort_keys=True)
        if key in self._cache:
            return self._cache[key]
        path = self.scratch / "candidate.json"
        path.write_text(json.dumps(self.scenario(values)))
        out = self.scratch / "candidate"
        failure = run_render(self.binary, path, self.trajectory, out, self.threads)
        if failure:
            raise RenderFailed(f"regolith render of {values} failed ({failure})")
        folder = Render(out)
        opts = CompareOptions(figures=False)
        result = {}
        for i, (real, f) in enumerate(self.reals):
            comparison = compare_frame(real, folder, f, opts)
            if i not in self.pixels:  # the first candidate (the start) fixes the real pixels
                self.pixels[i] = RealPixels.of(comparison)
            for name in ("all", "left", "right"):
                result[(i, name)] = part_statistics(comparison, self.pixels[i], name)
        self._cache[key] = result
        return result

    def loss_of(self, values: dict[str, float], parts: list[tuple[int, str]], floor: dict) -> float:
        stats = self.evaluate(values)
        value = loss([stats[p] for p in parts], [floor[p] for p in parts])
        self.trials.append({**values, "loss": value})
        return value


def search(cal: Calibration, start: dict[str, float], floor: dict, sweeps: int, max_renders: int, log=print) -> dict:
    """Coordinate search (module docstring); returns the best values found."""
    best = dict(start)
    best_loss = cal.loss_of(best, cal.fit_parts, floor)
    golden = (math.sqrt(5) - 1) / 2
    for sweep in range(sweeps):
        for p in cal.params:
            if len(cal._cache) >= max_renders:
                log(f"  calibrate: {max_renders} renders reached; stopped")
                return best
            here = p.position(best[p.key])
            grid = sorted(set([0.0, 0.25, 0.5, 0.75, 1.0, here]))
            enable = {p.needs[0]: p.needs[1]} if p.needs and best.get(p.needs[0]) == 0 else {}
            scored = []
            for t in grid:
                trial = {**best, **enable, p.key: p.value(t)}
                scored.append((cal.loss_of(trial, cal.fit_parts, floor), t))
            scored.sort()
            loss_t, t_best = scored[0]
            # Golden-section steps within the neighbours of the best grid point.
            i = grid.index(t_best)
            a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
            for _ in range(3):
                if len(cal._cache) >= max_renders or b - a < 0.02:
                    break
                c, d = b - golden * (b - a), a + golden * (b - a)
                lc = cal.loss_of({**best, **enable, p.key: p.value(c)}, cal.fit_parts, floor)
                ld = cal.loss_of({**best, **enable, p.key: p.value(d)}, cal.fit_parts, floor)
                if lc < ld:
                    b = d
                    if lc < loss_t:
                        loss_t, t_best = lc, c
                else:
                    a = c
                    if ld < loss_t:
                        loss_t, t_best = ld, d
            if loss_t < best_loss:
                best, best_loss = {**best, **enable, p.key: p.value(t_best)}, loss_t
            log(f"  sweep {sweep + 1}, {p.key} = {best[p.key]:.6g}: loss {best_loss:.4f} ({len(cal._cache)} renders)")
    return best


# --- the command ----------------------------------------------------------------------------------
def run(real_paths: list[Path], render: Render, frames: list[int] | None, params: list[Parameter], out: Path,
        fit_frames: int | None = None, sweeps: int = 2, max_renders: int = 80, spp: int | None = None,
        threads: int | None = None, log=print, argv=None) -> pd.DataFrame:
    if not params:
        params = default_parameters(render.scenario)
        log("calibrate: no --param: fitting " + ", ".join(p.key for p in params))
    for p in params:
        if get_key(render.scenario, p.key) is None:
            raise CalibrationError(f"--param {p.key}: not a key of {render.path}/manifest.json's scenario")
        start_value(render.scenario, p.key)
    pairs = pairs_of(real_paths, render, frames)
    reals = [(reader.read(path), f) for path, f in pairs]
    scratch = Path(tempfile.mkdtemp(prefix="regolith-calibrate-"))
    try:
        cal = Calibration(render, reals, params, scratch, spp, threads)
        n = len(reals)
        if n >= 2:
            k = n - 1 if fit_frames is None else fit_frames
            if not 1 <= k < n:
                raise CalibrationError(f"--fit-frames {k}: expected 1 to {n - 1} of the {n} pairs")
            cal.fit_parts = [(i, "all") for i in range(k)]
            cal.score_parts = [(i, "all") for i in range(k, n)]
        else:
            cal.fit_parts, cal.score_parts = [(0, "left")], [(0, "right")]
        start = {p.key: (int(round(v)) if p.integer else v)
                 for p in params for v in [start_value(render.scenario, p.key)]}
        before = cal.evaluate(start)
        floor = {part: s["ncc"] - NCC_GUARD for part, s in before.items()}
        log(f"calibrate: {len(params)} parameter(s), fit on {cal.fit_parts}, scored on {cal.score_parts}")
        fitted = search(cal, start, floor, sweeps, max_renders, log)
        after = cal.evaluate(fitted)
        out.mkdir(parents=True, exist_ok=True)
        report = write(out, cal, start, fitted, before, after, argv)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return report


STATISTICS = ["psd_slope", "hf_power_ratio", "hist_w1_sigma", "shadow_fraction", "keypoint_density", "ncc",
              "shift_px"]


def write(out: Path, cal: Calibration, start: dict, fitted: dict, before: dict, after: dict, argv) -> pd.DataFrame:
    import tomli_w
    rows = []
    for role, parts in (("fit", cal.fit_parts), ("score", cal.score_parts)):
        for pair, part in parts:
            frame = cal.reals[pair][1]
            b, a = before[(pair, part)], after[(pair, part)]
            for stat in STATISTICS:
                real_key, render_key = (f"{stat}_real", f"{stat}_render")
                if real_key in b:
                    rows.append({"frame": frame, "part": role, "region": part, "statistic": stat,
                                 "real": b[real_key], "before": b[render_key], "after": a[render_key]})
                else:  # render-only statistics (NCC, shift, the HF power ratio real/render)
                    rows.append({"frame": frame, "part": role, "region": part, "statistic": stat,
                                 "real": 1.0 if stat == "hf_power_ratio" else float("nan"),
                                 "before": b[stat], "after": a[stat]})
            for lo, hi in boulders.BINS_PX:  # the bins the real frame resolves
                name = boulders.bin_name(lo, hi)
                if b.get(f"{name}_resolved") == 1.0:
                    rows.append({"frame": frame, "part": role, "region": part, "statistic": name,
                                 "real": b[f"{name}_real"], "before": b[f"{name}_render"],
                                 "after": a[f"{name}_render"]})
    report = pd.DataFrame(rows)
    report.to_csv(out / "report.csv", index=False, float_format="%.6g")
    pd.DataFrame([{"key": p.key, "low": p.low, "high": p.high, "log": p.log, "start": start[p.key],
                   "fitted": fitted[p.key]} for p in cal.params]).to_csv(out / "params.csv", index=False)
    pd.DataFrame(cal.trials).to_csv(out / "trials.csv", index=False, float_format="%.6g")
    scenario = cal.scenario(fitted)
    shutil.copyfile(cal.trajectory, out / "trajectory.csv")
    scenario.setdefault("trajectory", {})["file"] = "trajectory.csv"
    for key in [k for k in scenario["trajectory"] if k != "file"]:
        del scenario["trajectory"][key]  # generator keys beside a file would be refused
    scenario.setdefault("output", {})["dir"] = "calibrated"
    (out / "scenario.toml").write_text(
        f"# Written by python3 -m validation calibrate ({' '.join(argv or [])}): {cal.render.path}'s scenario\n"
        "# with the fitted keys (params.csv), rendering the rows it was fitted on (trajectory.csv here).\n"
        + tomli_w.dumps(_toml_ready(scenario)))
    lines = ["# calibrate", "", f"Render folder: {cal.render.path}; fitted on {cal.fit_parts}, scored on "
             f"{cal.score_parts} (pair, region).", "", "| key | start | fitted |", "|---|---|---|"]
    lines += [f"| `{p.key}` | {start[p.key]:.6g} | {fitted[p.key]:.6g} |" for p in cal.params]
    lines += ["", "| frame | part | statistic | real | before | after |", "|---|---|---|---|---|---|"]
    lines += [f"| {r.frame} | {r.part} ({r.region}) | {r.statistic} | {r.real:.4g} | {r.before:.4g} | {r.after:.4g} |"
              for r in report.itertuples()]
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    return report


def _toml_ready(value):
    """None has no TOML form: keys without a value are left out (the program's default)."""
    if isinstance(value, dict):
        return {k: _toml_ready(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_toml_ready(v) for v in value]
    return value
