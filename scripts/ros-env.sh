#!/usr/bin/env bash
# Runs a command with DDS kept on this machine: discovery on loopback only and a
# per-run domain id (unless the caller chose one), so parallel runs do not see each other.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 100) + 1 ))}
export AMENT_PREFIX_PATH=${AMENT_PREFIX_PATH:-$(cd "$(dirname "$0")/.." && pwd)/.venv}
exec "$@"
