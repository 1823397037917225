#!/usr/bin/env bash
# The example consumer (examples/consumer) against the installed package: install the build
# tree into a fresh prefix, configure and build the consumer there, check that its link line
# has no Ceres, libtorch, simulator or statistics library, then run it on the shipped crazyflie
# bundle with a fresh certificate and plan: inside the tube without a push (exit 0), stopped
# by the monitor with one (exit 4), refused by the gate for a tampered certificate (exit 3).
#   consumer_test.sh SOURCE_DIR BUILD_DIR SAFED_EXECUTABLE WORK_DIR
set -euo pipefail
src=$1 build=$2 safed=$3 work=$4
rm -rf "$work"
mkdir -p "$work"
fail() { echo "FAIL: $*"; exit 1; }

cmake --install "$build" --prefix "$work/prefix" > "$work/install.log"
[ -f "$work/prefix/include/safed/version.h" ] || fail "no version header"
[ -f "$work/prefix/include/safed/controller/tube_monitor.h" ] || fail "no controller headers"
[ ! -e "$work/prefix/include/safed/certificates/signing.h" ] || fail "the issuing header is installed"
cmake -S "$src/examples/consumer" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" \
  -DCMAKE_BUILD_TYPE=Release > "$work/configure.log" || { cat "$work/configure.log"; fail "configure"; }
cmake --build "$work/build" -j2 > "$work/build.log" 2>&1 || { tail -40 "$work/build.log"; fail "build"; }
link="$work/build/CMakeFiles/safed_consumer.dir/link.txt"
[ -f "$link" ] || fail "no link line at $link"
if grep -Eiq 'ceres|torch|glog|gflags|cholmod|suitesparse|safed_(datasets|verify|certify|learn|certificates|execute|experiment|reports)' "$link"; then
  cat "$link"
  fail "the consumer's link line names a library the lightweight components must not link"
fi
grep -q "libsafed_planner.a" "$link" || fail "the link line does not name the installed planner: $(cat "$link")"

"$safed" key generate --out "$work/k" > /dev/null
"$safed" data generate --system crazyflie --mode uniform --samples 10800 --seed 13 --out "$work/val.csv" > /dev/null 2>&1
"$safed" certify --model "$src/models/crazyflie" --validation "$work/val.csv" --key "$work/k.key" \
  --seed 13 --out "$work/cert.json" > "$work/certify.log" 2>&1 || { cat "$work/certify.log"; fail "certify"; }
"$safed" plan --model "$src/models/crazyflie" --cert "$work/cert.json" --trust "$work/k.pub" \
  --scenario "$src/datasets/scenarios/crazyflie.json" --seed 1 --no-tree --out "$work/plan.json" > "$work/plan.log" 2>&1 \
  || { cat "$work/plan.log"; fail "plan"; }

consumer="$work/build/safed_consumer"
"$consumer" "$src/models/crazyflie" "$work/cert.json" "$work/k.pub" "$work/plan.json" > "$work/run.out"
cat "$work/run.out"
grep -q "inside the tube" "$work/run.out" || fail "the unpushed run did not stay inside"

set +e
"$consumer" "$src/models/crazyflie" "$work/cert.json" "$work/k.pub" "$work/plan.json" --push 1.0 > "$work/push.out"
rc=$?
set -e
cat "$work/push.out"
[ "$rc" -eq 4 ] || fail "a push of 1 per second: exit $rc, expected 4 (stopped by the monitor)"
grep -q "stopped at t = " "$work/push.out" || fail "no stop message"

sed 's/"payload":"eyJ/"payload":"eyK/' "$work/cert.json" > "$work/tampered.json"
set +e
"$consumer" "$src/models/crazyflie" "$work/tampered.json" "$work/k.pub" "$work/plan.json" 2> "$work/tampered.err"
rc=$?
set -e
[ "$rc" -eq 3 ] || fail "a tampered certificate: exit $rc, expected 3 ($(cat "$work/tampered.err"))"
echo "PASS"
