# shellcheck shell=bash
# Shared helpers of the hil/ scripts. Source it; do not run it.

# Repository root (hil/lib/..).
HIL_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
export HIL_ROOT

# Cache folder: AMB_HIL_CACHE, else $XDG_CACHE_HOME/amb-hil, else ~/.cache/amb-hil.
hil_cache_dir() {
    if [[ -n "${AMB_HIL_CACHE:-}" ]]; then
        printf '%s\n' "$AMB_HIL_CACHE"
    else
        printf '%s\n' "${XDG_CACHE_HOME:-$HOME/.cache}/amb-hil"
    fi
}

hil_log() { printf '%s: %s\n' "${HIL_PROG:-hil}" "$*" >&2; }
hil_die() {
    hil_log "error: $*"
    exit 1
}

# Runs a command as root: directly when root, else through sudo (non-interactive when
# HIL_SUDO_NONINTERACTIVE=1). Fails if neither is possible.
hil_as_root() {
    if [[ $EUID -eq 0 ]]; then
        "$@"
    elif command -v sudo >/dev/null 2>&1; then
        if [[ "${HIL_SUDO_NONINTERACTIVE:-0}" == 1 ]]; then
            sudo -n "$@"
        else
            sudo "$@"
        fi
    else
        hil_log "need root for: $* (no sudo)"
        return 1
    fi
}

# The venv's Python, with cantools (prepared by hil/setup). Tests read AMB_HIL_PYTHON.
hil_python() { printf '%s\n' "$(hil_cache_dir)/venv/bin/python"; }

# Interface the vcan tests use.
hil_iface() { printf '%s\n' "${AMB_HIL_VCAN_IFACE:-vcan0}"; }

# True if the interface exists and is up (IFF_UP in /sys/class/net/IF/flags).
hil_iface_up() {
    local flags
    flags="$(cat "/sys/class/net/$1/flags" 2>/dev/null)" || return 1
    (((flags & 1) != 0))
}

# True if this kernel can create vcan interfaces: the module is loaded, built in, or installed.
hil_native_vcan_possible() {
    [[ -d /sys/module/vcan ]] && return 0
    command -v modinfo >/dev/null 2>&1 && modinfo vcan >/dev/null 2>&1 && return 0
    return 1
}
