#!/usr/bin/env bash
# Debian/Ubuntu packages KinTeach's tests and GUI need beyond Python: Qt's X11/EGL/Mesa
# libraries, a virtual X server for the tests that need a real display, and the desktop-file
# checker used by the packaging test. Installs only what is missing; needs root (or sudo).
set -euo pipefail

packages=(
    xvfb xauth
    libegl1 libgl1 libglx-mesa0 libgl1-mesa-dri libopengl0
    libxkbcommon0 libxkbcommon-x11-0 libxcb-cursor0 libxcb-icccm4 libxcb-image0 libxcb-keysyms1
    libxcb-randr0 libxcb-render-util0 libxcb-shape0 libxcb-xinerama0 libxcb-xkb1 libxrender1 libxi6
    libfontconfig1 libdbus-1-3 fonts-dejavu-core
    desktop-file-utils
)

missing=()
for package in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if ! command -v apt-get >/dev/null 2>&1; then
    echo "system-deps.sh: not a Debian/Ubuntu system; install the equivalents of: ${missing[*]}" >&2
    exit 2
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
    if command -v sudo >/dev/null 2>&1; then sudo="sudo"; else
        echo "system-deps.sh: run as root to install: ${missing[*]}" >&2
        exit 2
    fi
fi
echo "Installing system packages: ${missing[*]}"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
