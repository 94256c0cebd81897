#!/usr/bin/env bash
# Install ROS 1 from Debian (rospy, rosmaster, the message packages) and build .venv-ros: a venv
# of the system interpreter, which is the one Debian's rospy is built for, that sees its
# dist-packages and has riskmpc[runtime] installed. Idempotent; needs root and apt-get.
set -euo pipefail
cd "$(dirname "$0")/.."
DEBS=(ros-core python3-rospy python3-rosmaster python3-std-msgs python3-geometry-msgs
      python3-nav-msgs python3-venv)
VENV=.venv-ros

missing=()
for deb in "${DEBS[@]}"; do
    status=$(dpkg-query -W -f='${db:Status-Status}' "$deb" 2>/dev/null || true)
    [ "$status" = installed ] || missing+=("$deb")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "installing ROS 1 from Debian: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt_install() { apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null; }
    # A fresh machine may have no (or outdated) package lists: update only when that fails.
    if ! apt_install 2>/dev/null; then
        apt-get update -qq
        apt_install
    fi
fi

/usr/bin/python3 -m venv --system-site-packages "$VENV"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check -e ".[runtime]"
# Debian's rospy next to pip's numpy, msgspec and zenoh in one interpreter.
"$VENV/bin/python" -c "import rospy, nav_msgs.msg, numpy, scipy, msgspec, zenoh, riskmpc"
touch "$VENV/.installed"
