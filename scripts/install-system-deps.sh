#!/usr/bin/env bash
# Installs the Debian packages MuJoCo's offscreen rendering needs (EGL / OSMesa) and libusb (which
# pyrealsense2 loads), when run as root.
# Without root it only reports what is missing; nothing else on the system is changed.
set -u
pkgs=(libegl1 libegl-mesa0 libgl1-mesa-dri libopengl0 libosmesa6 libusb-1.0-0)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
((${#missing[@]} == 0)) && exit 0
if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
  echo "installing system packages: ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq >/dev/null 2>&1 || true
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null || {
    echo "warning: could not install ${missing[*]}; rendering may fail" >&2; exit 0; }
else
  echo "warning: missing system packages for rendering: ${missing[*]} (install them as root)" >&2
fi
