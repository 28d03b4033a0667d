# Sourced by the scripts that take ocray-bench's workloads to the peers or
# the CLI: `vol_of NAME` prints the volume and TF of workload NAME
# (phantom, engine, mni) under $SHARED, space-separated.
vol_of() {
  case $1 in
    phantom) echo "$SHARED/data/phantom_256x256x256_uint8.raw $SHARED/conformance/tfs/phantom.json" ;;
    engine) echo "$SHARED/data/engine_256x256x128_uint8.raw $SHARED/peers/tfs/engine.json" ;;
    mni) echo "$SHARED/data/mni_icbm152_t1_tal_nlin_sym_09a_converted.nii.gz $SHARED/peers/tfs/brain.json" ;;
  esac
}
