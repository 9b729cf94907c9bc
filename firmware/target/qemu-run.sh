#!/usr/bin/env bash
# Runs one firmware image on an emulated MPS2 board and returns the image's semihosting exit code.
# Usage: qemu-run.sh BOARD IMAGE.elf   (BOARD: mps2-an500 = Cortex-M7, mps2-an386 = Cortex-M4F)
#
# -icount shift=10: every guest instruction advances virtual time by exactly 2^10 ns, so the
#   CMSDK timer (25 MHz, 40 ns a tick) measures instructions exactly (firmware/target/timing.cpp).
# -display none -serial null -monitor none: no terminal is needed (-nographic fails in CI).
# Semihosting output goes to QEMU's stderr; it is merged into stdout so ctest shows it in order.
# LANDER_QEMU_TIMEOUT (seconds, default 60) stops an image that hangs (e.g. a lockup).
set -u
if [ $# -lt 2 ]; then
  echo "usage: $0 BOARD IMAGE [ignored args]" >&2
  exit 2
fi
board=$1
image=$2
exec 2>&1
exec timeout "${LANDER_QEMU_TIMEOUT:-60}" qemu-system-arm -M "$board" \
  -display none -serial null -monitor none \
  -semihosting-config enable=on,target=native \
  -icount shift=10 \
  -kernel "$image"
