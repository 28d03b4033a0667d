#!/usr/bin/env bash
# Builds the Python module (python/, pyo3 + maturin) into a wheel, installs
# it in a venv under target/pyvenv and runs its pytest suite. Run from
# anywhere; needs python3-venv and python3-dev (scripts/setup.sh) and the
# CLI built (`cargo build --release`): the tests compare with its output.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
export PATH="$HOME/.cargo/bin:$PATH"
venv="$root/target/pyvenv"
# The system Python refuses `pip install`; a venv of its own does not.
# Kept between runs (target/ is ignored): pip only checks what is there.
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --disable-pip-version-check 'maturin>=1.5,<2' numpy pytest playwright
# The root's target folder: the third-party crates the root build compiled
# are reused (same release profile).
export CARGO_TARGET_DIR="$root/target"
rm -rf "$root/target/wheels"
(cd python && "$venv/bin/maturin" build --release --quiet -i "$venv/bin/python" --out "$root/target/wheels")
"$venv/bin/python" -m pip install -q --disable-pip-version-check --force-reinstall --no-deps "$root"/target/wheels/ocray-*.whl
# From python/tests, so `import ocray` is the installed wheel, not the
# source folder python/ocray.
cd python/tests
"$venv/bin/python" -m pytest -q -p no:cacheprovider "$@"
