#!/usr/bin/env bash
# Remove what packaging/install.sh installed for the current user. Settings, logs and the
# workspace (recordings and motions) are the user's work and stay.
set -euo pipefail

data=${XDG_DATA_HOME:-"$HOME/.local/share"}
desktop_dir=$(xdg-user-dir DESKTOP 2>/dev/null || echo "$HOME/Desktop")
bin="$HOME/.local/bin/kinteach"

rm -rf "$data/kinteach/app"
rmdir "$data/kinteach" 2>/dev/null || true
# Only our own link: a different program called kinteach stays.
if [ -L "$bin" ] && [ "$(readlink "$bin")" = "$data/kinteach/app/kinteach" ]; then rm -f "$bin"; fi
rm -f "$data/applications/kinteach.desktop" "$desktop_dir/kinteach.desktop"
rm -f "$data/icons/hicolor/256x256/apps/kinteach.png" "$data/icons/hicolor/scalable/apps/kinteach.svg"
command -v update-desktop-database >/dev/null 2>&1 && update-desktop-database -q "$data/applications" || true
echo "KinTeach removed. Your workspace, settings and logs were kept."
