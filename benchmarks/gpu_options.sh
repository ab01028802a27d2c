#!/usr/bin/env bash
# Issue 17: what compiler options buy the neighbour kernels (walks.KERNEL_SETTINGS), one step by kernel at 65k and
# 1M particles: the defaults, fast math, a register cap of 64 and of 48, and both. One device call (~6 min on an
# H100: each variant compiles its kernels). Staging as in gpu_walks.sh; a warm machine needs none.
source benchmarks/gpu_common.sh
run() {  # name, options...
  local name=$1; shift
  timeout 110 python benchmarks/step_breakdown.py --device cuda --steps 100 "$@" --out "$R/step-breakdown-$name.json" \
    2>&1 | grep -v -i "warn\|^Module" | grep "particles,"
  pack
}
run defaults
run fast-math --fast-math
run regs64 --max-registers 64
run regs48 --max-registers 48
run fast-math-regs64 --fast-math --max-registers 64
run defaults-again
ls "$R"
