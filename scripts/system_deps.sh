#!/usr/bin/env bash
# Install the Debian packages headless MuJoCo rendering needs (EGL on Mesa), only when missing;
# with --browser also Chromium and its driver (the serve page's browser test).
set -euo pipefail
packages=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libgl1)
[ "${1:-}" = "--browser" ] && packages+=(chromium chromium-driver)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing Debian packages: ${missing[*]}"
if [ "$(id -u)" -eq 0 ]; then
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
elif command -v sudo >/dev/null 2>&1; then
  sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
else
  echo "error: missing Debian packages ${missing[*]}; install them as root" >&2
  exit 1
fi
