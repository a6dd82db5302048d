#!/usr/bin/env bash
# Re-run the one tuning procedure (docs/contest.md) for every controller with gains and write
# the shipped presets presets/controller/tuned-<kind>.toml. Run it after any change to the
# plant, the scenarios, the controllers or the cost: the test
# `shipped_presets_are_the_tuners_output` (crates/sim/src/contest/tune.rs) fails until then.
# Then rebuild (the presets are embedded in the binary).
#
#   scripts/tune-presets.sh            # every controller, the settings below
#   BUDGET=10 scripts/tune-presets.sh pi-admittance
set -euo pipefail
cd "$(dirname "$0")/.."
SCENARIO=${SCENARIO:-paper-experiment}
LENGTH_MM=${LENGTH_MM:-400}
SEEDS=${SEEDS:-2}
BUDGET=${BUDGET:-30}
BASE=${BASE:-paper}
if [ $# -gt 0 ]; then
  KINDS=("$@")
else
  KINDS=(impedance pi-admittance pi-admittance-gs fdafc-normal fdafc fdafc-paper railmill)
fi
cargo build --release -p railmill
for k in "${KINDS[@]}"; do
  target/release/railmill tune --controller "$k" --scenario "$SCENARIO" --length-mm "$LENGTH_MM" \
    --seeds "$SEEDS" --budget "$BUDGET" --base "$BASE" --out "presets/controller/tuned-$k.toml"
done
