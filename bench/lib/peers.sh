# Sourced after machine.sh by the scripts that time ocray beside the peers
# (views.sh, oblique.sh, clinical.sh): the shared settings, a temporary
# folder removed at exit, `skip STEP` (listed in $SKIP) and `log`, and
# `prepare BIN...`: the release build of those binaries (step `build`) and
# the peers' set-up (step `setup`).
#
# Environment: SHARED (../shared), SKIP, CARGO_TARGET_DIR (target),
# OCRAY_PEERS_HOME (~/.cache/ocray-peers).

SHARED=${SHARED:-../shared}
SKIP=${SKIP:-}
TARGET=${CARGO_TARGET_DIR:-target}
V=${OCRAY_PEERS_HOME:-$HOME/.cache/ocray-peers}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
skip() { [[ " $SKIP " == *" $1 "* ]]; }
log() { echo "$(basename "$0"): $*" >&2; }
prepare() {
  local bins=() b
  for b in "$@"; do bins+=(--bin "$b"); done
  skip build || cargo build --release "${bins[@]}" >&2
  skip setup || "$SHARED/peers/setup.sh" >&2
}
