#!/usr/bin/env bash
# How often the shipped bundles certify on fresh validation draws, each draw with its own
# certify seed (models/README.md, "Fresh draws"): for each of crazyflie, quad10d and jackal,
# DRAWS draws (default 10) at the size and options models/README.md documents, one line per
# draw (seed, verdict, the reasons of a refusal) and a count. Not run by ctest.
#
#   bench/shipped_fresh_draws.sh [DRAWS] [GOF_GATE]     # from the repository root, after a build
set -euo pipefail
cd "$(dirname "$0")/.."
draws="${1:-10}"
gate="${2:-interior}"
safed=build/src/cli/safed
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
"$safed" key generate --out "$work/k" > /dev/null

run() {  # system, data options, certify options
  local system="$1" data="$2" extra="$3" certified=0
  for i in $(seq 1 "$draws"); do
    local seed=$((7100 + i))
    # shellcheck disable=SC2086
    "$safed" data generate --system "$system" $data --seed "$seed" --out "$work/val.csv" \
      --quiet > /dev/null
    local out status=0
    # shellcheck disable=SC2086
    out="$("$safed" certify --model "models/$system" --validation "$work/val.csv" \
      --key "$work/k.key" --seed "$seed" --gof-gate "$gate" $extra --out "$work/c.json" 2>&1)" ||
      status=$?
    if [ "$status" -eq 0 ]; then
      certified=$((certified + 1))
      echo "$system seed $seed: certified"
    elif [ "$status" -eq 3 ]; then
      echo "$system seed $seed: refused: $(echo "$out" | grep 'error:' | sed 's/.*refused (//')"
    else
      echo "$out" >&2
      exit "$status"
    fi
  done
  echo "$system: $certified of $draws fresh draws certify (gate $gate)"
}

run crazyflie "--mode rollout --samples 10800" ""
run quad10d "--mode uniform --samples 100000" ""
run jackal "--mode rollout --terrain mixed --samples 110000" "--phi-batches 250"
