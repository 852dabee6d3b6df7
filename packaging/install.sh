#!/usr/bin/env bash
# Install the built bundle (dist/kinteach, from `make package`) for the current user:
#   ~/.local/share/kinteach/app/        the application
#   ~/.local/bin/kinteach               a command on PATH
#   ~/.local/share/applications/        the menu entry
#   ~/.local/share/icons/hicolor/       the icon
#   ~/Desktop/kinteach.desktop          a double-click launcher, if a Desktop folder exists
# Usage: packaging/install.sh [BUNDLE_DIR]      (undo with packaging/uninstall.sh)
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
bundle=${1:-"$here/../dist/kinteach"}
if [ ! -x "$bundle/kinteach" ]; then
    echo "install.sh: no built bundle at $bundle (expected $bundle/kinteach); run 'make package' first" >&2
    exit 2
fi
bundle=$(cd "$bundle" && pwd)

data=${XDG_DATA_HOME:-"$HOME/.local/share"}
app_dir="$data/kinteach/app"
bin_dir="$HOME/.local/bin"
menu_dir="$data/applications"
icons="$data/icons/hicolor"
desktop_dir=$(xdg-user-dir DESKTOP 2>/dev/null || echo "$HOME/Desktop")

# Check the bundle starts before replacing an installed version that works.
if ! QT_QPA_PLATFORM=offscreen KINTEACH_SETTINGS="$(mktemp -u)" "$bundle/kinteach" --smoke=0 >/dev/null 2>&1; then
    echo "install.sh: the bundle at $bundle fails its self-test; run '$bundle/kinteach --smoke' to see why" >&2
    exit 1
fi

mkdir -p "$app_dir.new" "$bin_dir" "$menu_dir" "$icons/256x256/apps" "$icons/scalable/apps"
cp -a "$bundle/." "$app_dir.new/"
rm -rf "$app_dir.old"
[ -d "$app_dir" ] && mv "$app_dir" "$app_dir.old"
mv "$app_dir.new" "$app_dir"
rm -rf "$app_dir.old"

ln -sfn "$app_dir/kinteach" "$bin_dir/kinteach"
cp "$here/../resources/icons/kinteach-256.png" "$icons/256x256/apps/kinteach.png"
cp "$here/../resources/icons/kinteach.svg" "$icons/scalable/apps/kinteach.svg"
exec_path=$(printf '%s' "$app_dir/kinteach" | sed 's/[&|\\]/\\&/g')  # safe inside sed's replacement
sed "s|@EXEC@|\"$exec_path\"|" "$here/kinteach.desktop" > "$menu_dir/kinteach.desktop"
chmod 644 "$menu_dir/kinteach.desktop"

if [ -d "$desktop_dir" ]; then
    cp "$menu_dir/kinteach.desktop" "$desktop_dir/kinteach.desktop"
    chmod 755 "$desktop_dir/kinteach.desktop"
    # GNOME launches desktop files only once they are marked trusted.
    command -v gio >/dev/null 2>&1 && gio set "$desktop_dir/kinteach.desktop" metadata::trusted true 2>/dev/null || true
fi
command -v update-desktop-database >/dev/null 2>&1 && update-desktop-database -q "$menu_dir" || true
command -v gtk-update-icon-cache >/dev/null 2>&1 && gtk-update-icon-cache -q -t "$icons" 2>/dev/null || true

echo "KinTeach installed in $app_dir"
echo "Start it from the applications menu, by double-clicking the desktop icon, or with: $bin_dir/kinteach"
case ":$PATH:" in *":$bin_dir:"*) ;; *) echo "(add $bin_dir to PATH to type just 'kinteach')" ;; esac
