#!/bin/sh
# The sim-to-real gap of the VBN methods on the Hayabusa2 ONC-T sequence of Ryugu
# (data/real/ryugu_onc/, four frames 448 s apart), from a clean checkout:
#
#   docs/gap_study.sh WORK [TRAJ.csv]
#
# 1. the trajectory: TRAJ.csv with its scenario fragment TRAJ.toml beside it (acquire's,
#    or refine --sequence's), else `python3 -m validation acquire` on the four frames;
# 2. regolith renders it (noise off, flow truth on; depth/ always written) with the plain model, with the
#    ryugu family preset, and with that preset calibrated to the frames (`validation calibrate`
#    at CAL_SIZE px with at most CAL_RENDERS renders, then rendered at SIZE);
# 3. `python3 -m validation gap` on each, and the three gap tables into docs/vbn-gap-ryugu.md.
#
# Environment: SIZE (renders, px, default 1024: the frames' own; smaller resamples them), SPP (4),
# CAL_SIZE (512), CAL_RENDERS (20), PYTHON (python3), REGOLITH_BIN (target/release/regolith),
# THREADS (renderer threads, default all cores), PAGE (docs/vbn-gap-ryugu.md).
set -eu
WORK=${1:?usage: docs/gap_study.sh WORK [TRAJ.csv]}
TRAJ=${2:-}
SIZE=${SIZE:-1024}
SPP=${SPP:-4}
CAL_SIZE=${CAL_SIZE:-512}
CAL_RENDERS=${CAL_RENDERS:-20}
PY=${PYTHON:-python3}
REGOLITH=${REGOLITH_BIN:-target/release/regolith}
export REGOLITH_BIN="$REGOLITH"
PAGE=${PAGE:-docs/vbn-gap-ryugu.md}
THREADS_ARG=""
[ -n "${THREADS:-}" ] && THREADS_ARG="--threads $THREADS"
REAL=data/real/ryugu_onc
MODEL=models/ryugu.ply
mkdir -p "$WORK"

if [ -z "$TRAJ" ]; then
    TRAJ="$WORK/ryugu.csv"
    $PY -m validation acquire $REAL/*.tif --model $MODEL --fov-deg 6.27 \
        --times 2018-07-10T06:05:08Z,2018-07-10T06:12:36Z,2018-07-10T06:20:04Z,2018-07-10T06:27:32Z \
        $THREADS_ARG -o "$TRAJ"
fi
FRAG="${TRAJ%.csv}.toml"
[ -f "$FRAG" ] || { echo "gap_study: $FRAG: no scenario fragment beside the trajectory" >&2; exit 2; }

# The fragment's camera scaled to N px (focal length and principal point with it: the same
# field), as --set options.
camera_set() {
    $PY - "$FRAG" "$1" <<'EOF'
import sys, tomllib
from pathlib import Path
path, n = Path(sys.argv[1]), int(sys.argv[2])
cam = tomllib.loads(path.read_text())["camera"]
s = n / max(cam["width"], cam["height"])
w, h = round(cam["width"] * s), round(cam["height"] * s)
f = [x * s for x in cam["focal_px"]]
c = [(x + 0.5) * s - 0.5 for x in cam["principal_point"]]  # pixel centres: (0, 0) the top-left one's
print(f"--set camera.width={w} --set camera.height={h} --set camera.focal_px=[{f[0]!r},{f[1]!r}] "
      f"--set camera.principal_point=[{c[0]!r},{c[1]!r}]")
EOF
}
VIEW=$(camera_set "$SIZE")
VIEW_CAL=$(camera_set "$CAL_SIZE")
TRUTH="--set sensor.noise=false --set truth.flow=true --set truth.landmarks=0"  # depth/ is always written

# shellcheck disable=SC2086
$REGOLITH render "$FRAG" --model $MODEL $VIEW $TRUTH --spp "$SPP" $THREADS_ARG --force --quiet --out "$WORK/plain"
# shellcheck disable=SC2086
$REGOLITH render "$FRAG" --model $MODEL --family ryugu $VIEW $TRUTH --spp "$SPP" $THREADS_ARG --force --quiet \
    --out "$WORK/family"
# shellcheck disable=SC2086
$REGOLITH render "$FRAG" --model $MODEL --family ryugu $VIEW_CAL $TRUTH --spp "$SPP" $THREADS_ARG --force --quiet \
    --out "$WORK/family-cal"
# shellcheck disable=SC2086
$PY -m validation calibrate $REAL/*.tif "$WORK/family-cal" --sweeps 1 --max-renders "$CAL_RENDERS" $THREADS_ARG -q
# shellcheck disable=SC2086
$REGOLITH render "$WORK/family-cal/calibrate/scenario.toml" $VIEW $TRUTH --spp "$SPP" $THREADS_ARG --force --quiet \
    --out "$WORK/calibrated"

for d in plain family calibrated; do
    $PY -m validation gap $REAL "$WORK/$d" -q
done

$PY - "$WORK" "$PAGE" "$TRAJ" "$SIZE" "$SPP" "$CAL_SIZE" "$CAL_RENDERS" <<'EOF'
import shutil, sys
from pathlib import Path
import pandas as pd
work, page, traj, size, spp, cal_size, cal_renders = sys.argv[1:]
work = Path(work)
figure = Path(page).parent / "images" / "vbn-gap-ryugu-klt.png"
figure.parent.mkdir(parents=True, exist_ok=True)
shutil.copy(work / "calibrated" / "gap" / "gap_tracks_klt.png", figure)
names = {"plain": "plain model", "family": "ryugu family preset", "calibrated": "ryugu family, calibrated"}
lines = ["# Sim-to-real gap: Hayabusa2 ONC-T, Ryugu", "",
         "Written by `docs/gap_study.sh` (see [vbn.md](vbn.md), its Sim-to-real gap section). The four ONC-T frames of "
         f"data/real/ryugu_onc/ against regolith's renders of the trajectory `{Path(traj).name}` at {size} px, "
         f"{spp} spp, noise off; the family calibrated at {cal_size} px with at most {cal_renders} renders. "
         "ratio = real / render; the goal is every ratio of the calibrated family in [0.75, 1.33].", ""]
for d, label in names.items():
    g = pd.read_csv(work / d / "gap" / "gap.csv")
    piv = g.pivot(index="method", columns="statistic", values="ratio")
    inside = g["ratio"].between(0.75, 1.33)
    lines += [f"## {label}", "", f"{int(inside.sum())} of {int(g['ratio'].notna().sum())} ratios in [0.75, 1.33].", "",
              "| method | statistic | real | render | ratio |", "|---|---|---|---|---|"]
    lines += [f"| {r.method} | {r.statistic} | {r.real:.4g} | {r.render:.4g} | {r.ratio:.3f} |" for r in g.itertuples()]
    lines += [""]
lines += ["![KLT on the real (top) and the calibrated family's (bottom) sequences, the tracks coloured by their error "
          f"against the flow truth](images/{figure.name})", ""]
Path(page).write_text("\n".join(lines))
print(f"gap_study: wrote {page}")
EOF
