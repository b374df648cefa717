#!/usr/bin/env bash
# The whole test suite through colcon: set up the checkout when needed, `colcon test` of
# every package, `colcon test-result --verbose`, and last a line with the count alone,
# e.g. "12 passed, 0 failed". Exits non-zero when a test failed or errored, or none ran.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

"$ROOT/scripts/setup.sh" --quiet
# shellcheck source=scripts/env.sh
. "$ROOT/scripts/env.sh"
# A ROS domain of its own, so that tests running beside a demo or another checkout don't
# see each other's nodes.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 100 + 1 ))}"
# Tests run offline, from what the setup installed.
export PIP_NO_INDEX=1
# The setup builds the compiled interior-point iterations (it needs gcc, as colcon does):
# a test fails if they are missing, so that CI always runs them.
export TLP_REQUIRE_NATIVE="${TLP_REQUIRE_NATIVE:-1}"

cd "$ROOT"
colcon_args=(--base-paths . tlp_planner_interfaces
  --event-handlers console_direct+ desktop_notification- terminal_title- status-)

colcon test-result --delete-yes >/dev/null 2>&1 || true
test_rc=0
# A hung test fails the run after TLP_TEST_TIMEOUT seconds (default 1 h) instead of
# holding CI to its limit.
timeout --signal=INT --kill-after=60 "${TLP_TEST_TIMEOUT:-3600}" \
  "$TLP_VENV/bin/python" -c \
  'import sys; from colcon_core.command import main; sys.argv[0] = "colcon"; sys.exit(main())' \
  test "${colcon_args[@]}" || test_rc=$?

echo
colcon test-result --verbose || true
summary="$(colcon test-result --all | grep -E '^Summary: ' | tail -n 1 || true)"
# colcon writes the singular for one ("1 test", "1 error", "1 failure")
if [[ ! "$summary" =~ ^Summary:\ ([0-9]+)\ tests?,\ ([0-9]+)\ errors?,\ ([0-9]+)\ failures?,\ ([0-9]+)\ skipped ]]; then
  echo "test.sh: no summary from 'colcon test-result --all' (colcon test exit code $test_rc)" >&2
  echo "0 passed, 0 failed"
  exit 1
fi
tests="${BASH_REMATCH[1]}"
errors="${BASH_REMATCH[2]}"
failures="${BASH_REMATCH[3]}"
skipped="${BASH_REMATCH[4]}"
passed=$(( tests - errors - failures - skipped ))
failed=$(( errors + failures ))

rc=0
if [ "$test_rc" -ne 0 ]; then
  echo "test.sh: colcon test exited with $test_rc" >&2
  rc=1
fi
if [ "$tests" -eq 0 ]; then
  echo "test.sh: no test ran" >&2
  rc=1
fi
[ "$failed" -eq 0 ] || rc=1

line="$passed passed, $failed failed"
[ "$skipped" -eq 0 ] || line="$line, $skipped skipped"
echo "$line"
exit "$rc"
