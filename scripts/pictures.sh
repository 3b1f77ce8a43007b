#!/usr/bin/env bash
# Regenerates docs/pictures/: one picture of each kind cotnav draws (map, plan, label previews,
# C-SAM's confidence figure and preview, a run's report), on the tiny synthetic world of seed 5.
# Usage: bash scripts/pictures.sh   (after `cargo build --release`)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="$root/target/release"
out="$root/docs/pictures"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$bin/cotnav" synth --preset tiny --seed 5 --out "$work/world"
"$bin/cotnav" label "$work/world" --set sl-sam --preview
"$bin/cotnav" confidence "$work/world" --set steps=20 --set batch_size=2 --preview
"$bin/cotnav" map "$work/world" --labels sl-sam --out "$work/map"
ends=$(python3 - "$work/world/keyframes.csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
at = lambda f: rows[int(f * len(rows))]
print(" ".join(f"{float(at(f)['tx']):.2f},{float(at(f)['ty']):.2f}" for f in (0.0, 0.9)))
PY
)
read -r start goal <<<"$ends"
"$bin/cotnav" plan "$work/map" --start="$start" --goal="$goal"
cat > "$work/run.toml" <<TOML
name = "pictures"
output_dir = "$work/runs"
height = 64
width = 96
[data]
dataset = "$work/world"
label_set = "sl-sam"
[optim]
batch_size = 4
steps = 40
lr = 1e-3
TOML
"$bin/train" --config "$work/run.toml"
mkdir -p "$out"
cp "$work/map/cot.png" "$out/cot.png"
cp "$work/map/plan.png" "$out/plan.png"
cp "$work/world/labels/sl-sam/preview/000010.png" "$out/preview-sl-sam.png"
cp "$work/world/labels/c-sam/preview/000010.png" "$out/preview-c-sam.png"
cp "$work/world/labels/c-sam/confidence.png" "$out/confidence.png"
cp "$work/runs/pictures/report.png" "$out/report.png"
echo "wrote $out"
