#!/usr/bin/env bash
# Install what the vcan-in-a-VM harness needs on the host; safe to run again (fast when done).
#
#   Debian packages: qemu-system-x86 (TCG emulator), linux-image-amd64 (a kernel with CAN as
#                    modules: the host kernel has no CAN), can-utils (candump/cansend in the guest),
#                    busybox-static (vng builds an initramfs for Debian's modular kernel from it and
#                    fails with "initramfs is needed, and no busybox was found" without it)
#   PyPI:            virtme-ng (`vng`) in its own venv, $VNG_VENV (default /opt/vng)
#
# Needs root only when something is missing. Environment:
#   VNG_VENV      venv for virtme-ng          (default /opt/vng)
#   VNG_VERSION   pip requirement for it      (default virtme-ng==1.42, the version verified)
set -euo pipefail

VNG_VENV=${VNG_VENV:-/opt/vng}
VNG_VERSION=${VNG_VERSION:-virtme-ng==1.42}
APT_PACKAGES=(qemu-system-x86 linux-image-amd64 can-utils busybox-static)

say() { printf 'setup_host: %s\n' "$*"; }
die() { printf 'setup_host: ERROR: %s\n' "$*" >&2; exit 1; }

is_installed() {
    [ "$(dpkg-query -W -f='${Status}' "$1" 2>/dev/null)" = "install ok installed" ]
}

need_root() {
    [ "$(id -u)" -eq 0 ] || die "$1 is missing and installing it needs root: run 'sudo $0'"
}

started=$(date +%s)

# --- Debian packages -----------------------------------------------------------------------
missing=()
for pkg in "${APT_PACKAGES[@]}"; do
    is_installed "$pkg" || missing+=("$pkg")
done
if [ ${#missing[@]} -eq 0 ]; then
    say "apt: ${APT_PACKAGES[*]} already installed, skipped"
else
    need_root "Debian package(s) ${missing[*]}"
    say "apt: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    # update first: on a fresh machine the package lists are empty or stale
    apt-get update -q
    apt-get install -y -q -o Dpkg::Use-Pty=0 --no-install-recommends "${missing[@]}" </dev/null
    say "apt: installed ${missing[*]}"
fi

# The guest kernel: newest /boot/vmlinuz-* with its module tree (vcan.ko lives there).
kernel=$(printf '%s\n' /boot/vmlinuz-* | sort -V | tail -n 1)
[ -e "$kernel" ] || die "no /boot/vmlinuz-* after installing linux-image-amd64"
kver=${kernel#/boot/vmlinuz-}
[ -d "/lib/modules/$kver" ] || die "kernel $kernel has no /lib/modules/$kver"
find "/lib/modules/$kver" -name 'vcan.ko*' | grep -q . \
    || die "kernel $kver has no vcan module (CONFIG_CAN_VCAN): install a kernel that has it"
# Debian ships the image mode 0600: a non-root user cannot boot it without help
[ -r "$kernel" ] || die "cannot read $kernel"
say "kernel: $kernel (vcan module present)"

# --- virtme-ng -----------------------------------------------------------------------------
if [ -x "$VNG_VENV/bin/vng" ] && "$VNG_VENV/bin/vng" --version >/dev/null 2>&1; then
    say "vng: $("$VNG_VENV/bin/vng" --version 2>&1 | head -n 1) in $VNG_VENV, skipped"
else
    [ -w "$(dirname "$VNG_VENV")" ] || need_root "virtme-ng venv $VNG_VENV"
    # Debian's own python3 when present: it stays put when pyenv or the project venv change
    py=/usr/bin/python3
    [ -x "$py" ] || py=$(command -v python3) || die "no python3 to make $VNG_VENV"
    say "vng: creating $VNG_VENV with $py and installing $VNG_VERSION"
    rm -rf "$VNG_VENV"
    "$py" -m venv "$VNG_VENV"
    "$VNG_VENV/bin/pip" install --quiet --disable-pip-version-check "$VNG_VERSION" </dev/null
    "$VNG_VENV/bin/vng" --version >/dev/null 2>&1 || die "vng in $VNG_VENV does not run"
    say "vng: installed $("$VNG_VENV/bin/vng" --version 2>&1 | head -n 1)"
fi

say "done in $(( $(date +%s) - started )) s"
