# shellcheck shell=bash
# User-mode Linux (UML) kernel with vcan, for hosts whose kernel has no CAN. Source it after
# common.sh; do not run it.
#
# The kernel is Debian's `user-mode-linux` package from sid (the bookworm and trixie builds panic
# at boot on some CPUs: "ptrace set fp regs failed"), which needs sid's glibc; both are fetched
# with a private apt configuration (the system's apt sources are never changed), unpacked under
# the cache folder, and the kernel binary is pointed at that glibc with patchelf. It boots with
# the host's root filesystem (hostfs), so the host's files, paths and tools are visible inside.

HIL_UML_SUITE="${AMB_HIL_UML_SUITE:-sid}"
HIL_UML_MIRROR="${AMB_HIL_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
HIL_UML_KEYRING="${AMB_HIL_DEBIAN_KEYRING:-/usr/share/keyrings/debian-archive-keyring.gpg}"
# CAN modules, in load order.
HIL_UML_MODULES=(can can-raw can-bcm can-dev vcan)

uml_dir() { printf '%s\n' "$(hil_cache_dir)/uml"; }

# True if a prepared kernel is in the cache and runs.
uml_ready() {
    local u
    u="$(uml_dir)"
    [[ -f "$u/READY" && -x "$u/linux" && -d "$u/modules" ]] || return 1
    "$u/linux" --version >/dev/null 2>&1
}

# Downloads, unpacks and patches the kernel, then boots it once to check vcan works.
uml_prepare() {
    local u
    u="$(uml_dir)"
    mkdir -p "$u"
    (
        # One preparer at a time; a second one waits, then finds the kernel ready.
        exec 9>"$u.lock"
        flock 9
        if uml_ready; then
            hil_log "UML kernel: ready in $u ($(cat "$u/READY"))"
            exit 0
        fi
        _uml_fetch "$u"
        _uml_smoke_test
        rm -rf "$u/apt" "$u/debs"
    )
}

_uml_fetch() {
    local u="$1" arch d ver libdir
    arch="$(dpkg --print-architecture 2>/dev/null || uname -m)"
    [[ "$arch" == amd64 ]] || hil_die "UML kernel: only amd64 hosts are supported (this is $arch)"
    for d in apt-get dpkg patchelf flock; do
        command -v "$d" >/dev/null 2>&1 || hil_die "UML kernel: '$d' is missing (run hil/setup)"
    done
    [[ -r "$HIL_UML_KEYRING" ]] ||
        hil_die "UML kernel: no Debian archive keyring at $HIL_UML_KEYRING (package debian-archive-keyring)"

    hil_log "UML kernel: fetching user-mode-linux and libc6 from Debian $HIL_UML_SUITE into $u"
    rm -rf "$u/apt" "$u/debs" "$u/root" "$u/linux" "$u/modules" "$u/READY"
    mkdir -p "$u/apt/lists/partial" "$u/apt/cache/archives/partial" "$u/apt/sources.list.d" \
        "$u/apt/preferences.d" "$u/debs"
    printf 'deb [signed-by=%s] %s %s main\n' "$HIL_UML_KEYRING" "$HIL_UML_MIRROR" "$HIL_UML_SUITE" \
        >"$u/apt/sources.list"
    : >"$u/apt/status"
    local -a apt_opts=(
        -o "Dir::Etc::SourceList=$u/apt/sources.list"
        -o "Dir::Etc::SourceParts=$u/apt/sources.list.d"
        -o "Dir::Etc::Preferences=$u/apt/preferences"
        -o "Dir::Etc::PreferencesParts=$u/apt/preferences.d"
        -o "Dir::State::Lists=$u/apt/lists"
        -o "Dir::State::status=$u/apt/status"
        -o "Dir::Cache=$u/apt/cache"
        -o "APT::Architecture=amd64"
        -o "APT::Architectures=amd64"
        -o "Acquire::Languages=none"
        -o "Acquire::IndexTargets::deb::DEP-11::DefaultEnabled=false"
        -o "Acquire::IndexTargets::deb::DEP-11-icons::DefaultEnabled=false"
        -o "Acquire::IndexTargets::deb::DEP-11-icons-small::DefaultEnabled=false"
        -o "Acquire::IndexTargets::deb::CNF::DefaultEnabled=false"
        -o "Debug::NoLocking=1"
    )
    # As root, apt would hand the download to the _apt user, who cannot write to the cache.
    [[ $EUID -ne 0 ]] || apt_opts+=(-o "APT::Sandbox::User=root")
    apt-get "${apt_opts[@]}" -qq update || hil_die "UML kernel: apt-get update ($HIL_UML_SUITE) failed"
    (cd "$u/debs" && apt-get "${apt_opts[@]}" -q download user-mode-linux libc6) ||
        hil_die "UML kernel: apt-get download failed"

    for d in "$u"/debs/*.deb; do
        dpkg -x "$d" "$u/root" || hil_die "UML kernel: cannot unpack $d"
    done
    ver="$(dpkg-deb -f "$u"/debs/user-mode-linux_*.deb Version) libc6 $(dpkg-deb -f "$u"/debs/libc6_*.deb Version)"
    libdir="$u/root/usr/lib/x86_64-linux-gnu"
    [[ -x "$u/root/usr/bin/linux.uml" && -e "$libdir/ld-linux-x86-64.so.2" ]] ||
        hil_die "UML kernel: unexpected package layout under $u/root"
    cp "$u/root/usr/bin/linux.uml" "$u/linux.new"
    patchelf --set-interpreter "$libdir/ld-linux-x86-64.so.2" --set-rpath "$libdir" "$u/linux.new" ||
        hil_die "UML kernel: patchelf failed"
    mv "$u/linux.new" "$u/linux"
    local kver
    kver="$("$u/linux" --version)" || hil_die "UML kernel: patched $u/linux does not run"
    [[ -d "$u/root/usr/lib/uml/modules/$kver" ]] ||
        hil_die "UML kernel: no modules for $kver under $u/root/usr/lib/uml/modules"
    ln -sfn "root/usr/lib/uml/modules/$kver" "$u/modules"
    printf 'user-mode-linux %s (kernel %s)\n' "$ver" "$kver" >"$u/READY.new"
}

_uml_smoke_test() {
    local u
    u="$(uml_dir)"
    hil_log "UML kernel: test boot (vcan check)"
    if ! HIL_UML_QUIET=1 _uml_boot "$u" "$PWD" ip -details link show "$(hil_iface)" >/dev/null; then
        rm -f "$u/READY.new"
        hil_die "UML kernel: test boot failed; rerun with AMB_HIL_UML_DEBUG=1 to see the kernel log"
    fi
    mv "$u/READY.new" "$u/READY"
    hil_log "UML kernel: ready in $u ($(cat "$u/READY"))"
}

# Variables passed into the UML init (which starts with an empty environment).
_uml_env_names() {
    local n
    for n in PATH HOME USER LOGNAME SHELL LANG LC_ALL TERM TZ CI NO_COLOR \
        RUST_BACKTRACE RUST_LOG RUST_TEST_THREADS RUST_TEST_NOCAPTURE RUST_MIN_STACK \
        RUSTUP_HOME RUSTUP_TOOLCHAIN CARGO_HOME CARGO_TARGET_DIR CARGO_TERM_COLOR \
        CARGO_MANIFEST_DIR TMPDIR ${AMB_HIL_UML_ENV:-}; do
        printf '%s\n' "$n"
    done
    compgen -e | grep '^AMB_HIL_' || true
}

# uml_run CWD CMD [ARGS...]: boots the kernel (preparing it if needed), creates the vcan
# interface, runs CMD in CWD and returns its exit status.
uml_run() {
    uml_ready || uml_prepare
    _uml_boot "$(uml_dir)" "$@"
}

_uml_boot() {
    local u="$1" cwd="$2"
    shift 2
    local iface run m f rc n start
    iface="$(hil_iface)"
    run="$(mktemp -d "${TMPDIR:-/tmp}/amb-hil-uml.XXXXXX")" || return 125

    {
        echo '#!/bin/bash'
        echo '# init of a user-mode Linux run, written by hil/lib/uml.sh'
        printf 'status=%q\n' "$run/status"
        printf 'iface=%q\n' "$iface"
        # shellcheck disable=SC2016 # written into the init script, expanded there
        echo 'finish() { echo "$1" >"$status"; sync; poweroff -f >/dev/null 2>&1 || halt -f >/dev/null 2>&1; }'
        echo 'mount -t proc proc /proc'
        echo 'stty -onlcr </dev/console 2>/dev/null'
        echo 'mount -t sysfs sysfs /sys'
        echo 'mkdir -p /dev/pts /dev/shm && mount -t devpts devpts /dev/pts && mount -t tmpfs tmpfs /dev/shm'
        echo 'export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin'
        echo 'ip link set lo up'
        for m in "${HIL_UML_MODULES[@]}"; do
            f="$(find -L "$u/modules/kernel" -name "$m.ko*" -print -quit)"
            if [[ -n "$f" ]]; then
                printf 'insmod %q || echo "UML init: insmod %s failed" >&2\n' "$f" "$m"
            fi
        done
        # shellcheck disable=SC2016 # written into the init script, expanded there
        {
            echo 'if ! { ip link add dev "$iface" type vcan && ip link set "$iface" mtu 72 && ip link set up "$iface"; }; then'
            echo '    echo "UML init: cannot create $iface" >&2; finish 125; fi'
        }
        echo 'set -a'
        while read -r n; do
            [[ -n "${!n+x}" ]] && printf '%s=%q\n' "$n" "${!n}"
        done < <(_uml_env_names | sort -u)
        printf 'AMB_HIL_VCAN_IFACE=%q\n' "$iface"
        echo 'set +a'
        printf 'cd %q || finish 125\n' "$cwd"
        printf 'cmd=('
        printf ' %q' "$@"
        printf ' )\n'
        if [[ -t 1 ]]; then
            # shellcheck disable=SC2016 # written into the init script, expanded there
            echo '"${cmd[@]}"; finish $?'
        else
            # The UML console is a terminal; when ours is not, hide that from CMD (no colours,
            # no terminal control codes in logs) by passing its output through a pipe.
            # shellcheck disable=SC2016 # written into the init script, expanded there
            echo '"${cmd[@]}" 2>&1 | cat; finish "${PIPESTATUS[0]}"'
        fi
    } >"$run/init"
    chmod +x "$run/init"

    # shellcheck disable=SC2054 # the commas belong to the con0 argument
    local -a args=(
        "mem=${AMB_HIL_UML_MEM:-1G}" seccomp=on rootfstype=hostfs rw "init=$run/init"
        "uml_dir=$run" con=null con0=null,fd:1
    )
    [[ "${AMB_HIL_UML_DEBUG:-0}" == 1 ]] || args+=(quiet loglevel=0)
    [[ "${HIL_UML_QUIET:-0}" == 1 ]] || hil_log "uml: booting user-mode Linux ($("$u/linux" --version)) with $iface; running: $*"
    start=$(date +%s%N)
    # `timeout` puts the kernel in a process group of its own, which a Ctrl-C on the terminal
    # does not reach: forward INT/TERM/HUP to it (timeout passes them on to the kernel).
    local tpid sig=
    timeout -k 10 "${AMB_HIL_UML_TIMEOUT:-3600}" "$u/linux" "${args[@]}" </dev/null &
    tpid=$!
    trap 'sig=INT; kill -TERM "$tpid" 2>/dev/null' INT
    trap 'sig=TERM; kill -TERM "$tpid" 2>/dev/null' TERM HUP
    while :; do
        rc=0
        wait "$tpid" || rc=$?
        kill -0 "$tpid" 2>/dev/null || break
    done
    trap - INT TERM HUP
    if [[ -n "$sig" ]]; then
        hil_log "uml: interrupted (SIG$sig); user-mode Linux stopped"
        rm -rf "$run"
        [[ "$sig" == INT ]] && return 130
        return 143
    fi
    [[ $rc -ne 124 ]] || hil_log "uml: timed out after ${AMB_HIL_UML_TIMEOUT:-3600} s (AMB_HIL_UML_TIMEOUT)"
    [[ "${HIL_UML_QUIET:-0}" == 1 ]] ||
        hil_log "uml: user-mode Linux exited after $((($(date +%s%N) - start) / 1000000))ms"
    if [[ -s "$run/status" ]]; then
        rc="$(cat "$run/status")"
    else
        hil_log "user-mode Linux reported no exit status (kernel exit code $rc; rerun with AMB_HIL_UML_DEBUG=1)"
        rc=125
    fi
    rm -rf "$run"
    return "$rc"
}
