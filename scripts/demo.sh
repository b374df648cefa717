#!/usr/bin/env bash
# The main job: set up the checkout when needed, then run tlp_demo, which starts the planner
# node, calls its PlanTrajectory service with the bundled Franka example, prints a summary
# and writes a plot. Arguments are passed to tlp_demo.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

"$ROOT/scripts/setup.sh" --quiet
# shellcheck source=scripts/env.sh
. "$ROOT/scripts/env.sh"
# A ROS domain of its own, so that other planners on this machine don't answer.
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 100 + 1 ))}"

cd "$ROOT"
exec tlp_demo "$@"
