#!/usr/bin/env bash
# Install ROS 1 (Noetic-era rospy, rosmaster, message packages) from Debian's own packages.
#
# Debian builds ROS 1 for its system python3 (3.11 on bookworm). rospy and the message packages
# are pure Python, so lcfusion's ROS adapter (src/lcfusion/adapters/ros/environment.py) makes them
# importable from the project's virtual environment by appending Debian's dist-packages
# directory to sys.path when the adapter is first used -- nothing else has to be configured.
#
# Idempotent: when every package is already installed it does nothing (no network access).
set -euo pipefail

PACKAGES=(
    ros-core
    python3-rospy
    python3-rosbag
    python3-std-msgs
    python3-sensor-msgs
    python3-nav-msgs
    python3-geometry-msgs
    python3-visualization-msgs
    python3-tf2-ros
)

missing=()
for package in "${PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$package")
    fi
done

if [ "${#missing[@]}" -eq 0 ]; then
    echo "install-ros: ROS 1 packages already installed"
    exit 0
fi

SUDO=()
if [ "$(id -u)" -ne 0 ]; then
    SUDO=(sudo)
fi

echo "install-ros: installing ${missing[*]}"
"${SUDO[@]}" apt-get update
DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
