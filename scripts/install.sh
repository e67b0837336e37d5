#!/usr/bin/env bash
# Installs everything the project needs into .venv (system packages via apt-get when root).
set -euo pipefail
cd "$(dirname "$0")/.."
# Debian packages the project needs: Chromium and its driver for the HMI's browser tests;
# a C++ toolchain and MatIEC's build tools to build OpenPLC's compiler and runtime from its source
# (pkg-config finds its bundled libmodbus, openssl makes its REST API's certificate, venv its web server's).
APT_PKGS="chromium chromium-driver g++ make bison flex autoconf automake libtool pkg-config openssl python3-venv mosquitto postgresql postgresql-15-postgis-3"
if [ -n "$APT_PKGS" ] && command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  missing=""
  for p in $APT_PKGS; do dpkg -s "$p" >/dev/null 2>&1 || missing="$missing $p"; done
  if [ -n "$missing" ]; then
    echo "install: apt-get install$missing"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $missing
  fi
fi
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/pip install -q --upgrade pip
.venv/bin/pip install -q -e ".[test]"
