#!/usr/bin/env bash
# Placeholder until the csea_msgs interface package lands (issue 3): nothing to build yet.
set -euo pipefail
echo "build_interfaces: no interface package yet"
