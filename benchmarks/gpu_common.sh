# Sourced by the gpu_*.sh scripts, run from the project root on the device: Warp from .gpu/b once a machine, a
# results folder $R that `pack` puts into $OUT/results.tgz (a call brings back at most 8 files: tar xzf it into a
# folder of your own), `quiet` to drop Warp's chatter, and the card named in card.txt.
set -u
[ -d ~/gpu-site/warp ] || bash .gpu/b/install.sh >/dev/null 2>&1
export PYTHONPATH=~/gpu-site
R=$(mktemp -d)
pack() { tar czf "$OUT/results.tgz" -C "$R" .; }
quiet() { grep -v -i "warn\|^Module" ; }
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader | tee "$R/card.txt"
