# Sourced by quickstart.sh and test.sh: installs the Debian packages that are missing, and nothing
# when all are present (dpkg -s first, so a second run never calls apt).
ensure_packages() {
  local missing=()
  local pkg
  for pkg in "$@"; do
    dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "lander: installing missing Debian packages: ${missing[*]}" >&2
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
      echo "lander: need root (or sudo) to install: ${missing[*]}" >&2
      return 1
    fi
  fi
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -q
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}"
}

# What every build needs.
LANDER_BUILD_PACKAGES=(cmake ninja-build g++ libeigen3-dev libcli11-dev nlohmann-json3-dev catch2 gnuplot-nox)
# The sweep engines of the tests (GNU parallel, a private single-node Slurm with munge).
LANDER_SWEEP_PACKAGES=(parallel slurm-wlm munge)
# Cortex-M cross builds and their processor-in-the-loop tests under QEMU (presets cortex-m7, cortex-m4f).
LANDER_TARGET_PACKAGES=(gcc-arm-none-eabi binutils-arm-none-eabi libnewlib-arm-none-eabi
  libstdc++-arm-none-eabi-newlib qemu-system-arm)
