#!/usr/bin/env bash
# One idempotent set-up for a fresh Debian 12 machine (root): system packages
# that ocray builds and tests against. Safe to run again: installs only what is
# missing and runs `apt-get update` only when something has to be installed.
set -euo pipefail

PACKAGES=(
  build-essential pkg-config
  # prlimit (util-linux; tests/limits.rs runs commands under an address-space limit)
  util-linux
  # Vulkan (lavapipe software driver, loader, validation layer, shader tools)
  mesa-vulkan-drivers libvulkan-dev vulkan-validationlayers
  libshaderc-dev glslang-dev spirv-tools
  # MPI cluster rendering (mpi crate needs libclang for bindgen)
  libopenmpi-dev openmpi-bin libclang-dev
  # The Python module (scripts/python-tests.sh: a venv, pyo3's headers)
  python3-venv python3-dev python3-pip
  # The viewer's browser test (python/tests/test_viewer_browser.py: Playwright drives this Chromium, never a downloaded one)
  chromium
)

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [ "${#missing[@]}" -gt 0 ]; then
  SUDO=""
  if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
  echo "setup: installing ${missing[*]}" >&2
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
  if [ -x "$HOME/.cargo/bin/cargo" ]; then
    echo "setup: cargo is in \$HOME/.cargo/bin; add it to PATH" >&2
  else
    echo "setup: no cargo found; install the rustup toolchain first" >&2
    exit 1
  fi
fi
