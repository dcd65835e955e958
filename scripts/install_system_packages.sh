#!/usr/bin/env bash
# The system libraries acrocur needs beyond Python packages: EGL and Mesa's software OpenGL,
# for MuJoCo's offscreen renderer on a machine with no GPU and no display (videos).
# Installs them with apt where they are missing; safe to run again and again.
set -euo pipefail

missing=()
ldconfig -p | grep -q 'libEGL.so.1 ' || missing+=(libegl1)
ldconfig -p | grep -q 'libEGL_mesa.so.0 ' || missing+=(libegl-mesa0)
compgen -G '/usr/lib/*/dri/swrast_dri.so' >/dev/null || missing+=(libgl1-mesa-dri)
[ ${#missing[@]} -eq 0 ] && exit 0

if ! command -v apt-get >/dev/null; then
    echo "acrocur: videos need EGL and Mesa (${missing[*]}); install them with your package manager" >&2
    exit 0  # everything but videos works without them
fi
sudo=()
if [ "$(id -u)" -ne 0 ]; then
    if ! sudo -n true 2>/dev/null; then
        echo "acrocur: videos need ${missing[*]}: sudo apt-get install ${missing[*]}" >&2
        exit 0
    fi
    sudo=(sudo -n)
fi
echo "acrocur: installing ${missing[*]} for offscreen rendering" >&2
"${sudo[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
