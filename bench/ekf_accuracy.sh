#!/usr/bin/env bash
# The estimator's accuracy table of issue 23, part 5: every paper scenario flown by the
# inversion controller on the FireFly with paper noise, seeds 1-5, and the flight's tracking
# RMS and the EKF's own RMS error (flatrate-fly's rms_position_error, rms_estimation_error).
# usage: bench/ekf_accuracy.sh [FLATRATE_FLY] > table.tsv   (two flights at a time)
set -euo pipefail
cd "$(dirname "$0")/.."
fly=${1:-build/examples/flatrate-fly}
scenarios=${SCENARIOS:-"hover diagonal square-acceleration square-jerk square-snap fast fast3d outdoor rotor-failure gust dropout"}
seeds=${SEEDS:-"1 2 3 4 5"}
one() {  # fly scenario seed
  "$1" --urdf examples/models/firefly.urdf --scenario "$2" --seed "$3" --noise paper |
    python3 -c 'import json,sys; r=json.load(sys.stdin); print("\t".join([sys.argv[1], sys.argv[2], "%.6g" % r["rms_position_error"], "%.6g" % r["rms_estimation_error"], str(r["crashed"])]))' "$2" "$3"
}
export -f one
printf 'scenario\tseed\trms_position_error\trms_estimation_error\tcrashed\n'
for s in $scenarios; do for k in $seeds; do echo "$fly $s $k"; done; done |
  xargs -P 2 -L 1 bash -c 'one "$0" "$1" "$2"' | sort -k1,1 -k2,2n
