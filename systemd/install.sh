#!/usr/bin/env bash
# Installs the UAM flight stack as systemd services, or removes it.
#
#   systemd/install.sh [--prefix DIR] [--bin-dir DIR] [--rt] [--dry-run]
#   systemd/install.sh --uninstall [--purge] [--prefix DIR] [--dry-run]
#
# Without --prefix: binaries to /usr/local/bin, units to /etc/systemd/system,
# configuration to /etc/uam and /etc/iceoryx2, the udev rule to
# /etc/udev/rules.d, the tmpfiles entry to /etc/tmpfiles.d; creates the
# system user and group `uam` and reloads systemd and udev. Needs root.
#
# With --prefix DIR everything goes under DIR (DIR/bin, DIR/etc/...), the
# units' ExecStart= and EnvironmentFile= point inside DIR, and no user is
# created and nothing is reloaded: for staging a package or an image.
#
# Every line of output is one action: `file PATH`, `link PATH -> TARGET`,
# `keep PATH` (existing configuration is never overwritten), `remove PATH`,
# `user NAME`, `run COMMAND`; `#` lines are notes. --dry-run prints exactly
# the same lines and changes nothing.

set -euo pipefail

SERVICES=(uam-recorder uam-mocap uam-estimator uam-planner uam-arm-driver uam-mavlink-bridge)
# The control path: the services the real-time drop-in is for. The recorder
# stays on the normal scheduler, so that compressing a chunk never holds a
# core the control path waits for.
RT_SERVICES=(uam-mocap uam-estimator uam-planner uam-arm-driver uam-mavlink-bridge)
BINARIES=("${SERVICES[@]}" uam)
# Installed (binary and unit) only when built: `cargo build --release -p
# uam-zenoh-bridge --features zenoh`. Not in uam.target's Also=: enable it
# by name.
OPTIONAL=(uam-zenoh-bridge)
USER_NAME=uam

SRC_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
REPO_DIR=$(dirname "$SRC_DIR")

PREFIX=""
BIN_SRC=""
DRY=0
UNINSTALL=0
PURGE=0
RT=0

usage() {
    sed -n '2,19s/^# \{0,1\}//p' "${BASH_SOURCE[0]}"
    cat <<EOF

Options:
  --prefix DIR   install under DIR instead of / and /usr/local
  --bin-dir DIR  where the built binaries are (default: \$CARGO_TARGET_DIR/release
                 or target/release of the repository)
  --rt           enable the real-time drop-in (uam-rt.conf) for the control
                 path's services (not the recorder)
  --dry-run      print what would be done, change nothing
  --uninstall    remove binaries, units, udev rule and tmpfiles entry
                 (configuration stays)
  --purge        with --uninstall: remove the configuration and the user too
EOF
}

die() {
    echo "install.sh: $*" >&2
    exit 1
}

while [ $# -gt 0 ]; do
    case "$1" in
    --prefix) [ $# -ge 2 ] || die "--prefix needs a directory"; PREFIX=$2; shift ;;
    --prefix=*) PREFIX=${1#--prefix=} ;;
    --bin-dir) [ $# -ge 2 ] || die "--bin-dir needs a directory"; BIN_SRC=$2; shift ;;
    --bin-dir=*) BIN_SRC=${1#--bin-dir=} ;;
    --rt) RT=1 ;;
    --dry-run) DRY=1 ;;
    --uninstall) UNINSTALL=1 ;;
    --purge) PURGE=1 ;;
    -h | --help) usage; exit 0 ;;
    *) usage >&2; die "unknown option: $1" ;;
    esac
    shift
done

[ $PURGE -eq 0 ] || [ $UNINSTALL -eq 1 ] || die "--purge only goes with --uninstall"

if [ -n "$PREFIX" ]; then
    [ "$PREFIX" != "/" ] || die "--prefix / : leave --prefix out for a system install"
    case "$PREFIX" in /*) ;; *) PREFIX="$PWD/$PREFIX" ;; esac
    PREFIX=${PREFIX%/}
    BIN_DIR=$PREFIX/bin
    ETC=$PREFIX/etc
    SYSTEM=0
else
    BIN_DIR=/usr/local/bin
    ETC=/etc
    SYSTEM=1
fi
UNIT_DIR=$ETC/systemd/system
UAM_ETC=$ETC/uam
IOX_ETC=$ETC/iceoryx2
UDEV_DIR=$ETC/udev/rules.d
TMPFILES_DIR=$ETC/tmpfiles.d

[ -n "$BIN_SRC" ] || BIN_SRC=${CARGO_TARGET_DIR:-$REPO_DIR/target}/release

if [ $SYSTEM -eq 1 ] && [ $DRY -eq 0 ] && [ "$(id -u)" -ne 0 ]; then
    die "a system install changes /etc and /usr/local: run it as root (or use --prefix / --dry-run)"
fi

HAVE_SYSTEMD=0
[ -d /run/systemd/system ] && HAVE_SYSTEMD=1

# Escapes a path for the replacement side of a sed s|||.
sed_escape() { printf '%s' "$1" | sed -e 's/[\\|&]/\\&/g'; }

# Rewrites the standard paths in a shipped file to this install's paths.
rewrite() {
    sed -e "s|/usr/local/bin/|$(sed_escape "$BIN_DIR")/|g" \
        -e "s|/etc/uam/|$(sed_escape "$UAM_ETC")/|g" \
        -e "s|/etc/systemd/system/|$(sed_escape "$UNIT_DIR")/|g" "$1"
}

# put SRC DEST MODE [rewrite]: writes a file (replacing an older one).
put() {
    echo "file $2"
    [ $DRY -eq 1 ] && return 0
    mkdir -p "$(dirname "$2")"
    local tmp
    tmp=$(mktemp "$(dirname "$2")/.uam-install.XXXXXX")
    if [ "${4:-}" = rewrite ]; then rewrite "$1" >"$tmp"; else cat "$1" >"$tmp"; fi
    chmod "$3" "$tmp"
    mv -f "$tmp" "$2"
}

# put_config SRC DEST MODE [rewrite]: like put, but keeps an existing file.
put_config() {
    if [ -e "$2" ] || [ -L "$2" ]; then
        echo "keep $2"
    else
        put "$@"
    fi
}

# link DEST TARGET
link() {
    echo "link $1 -> $2"
    [ $DRY -eq 1 ] && return 0
    mkdir -p "$(dirname "$1")"
    ln -sfn "$2" "$1"
}

# remove PATH: removes a file or link if there is one.
remove() {
    if [ -e "$1" ] || [ -L "$1" ]; then
        echo "remove $1"
        [ $DRY -eq 1 ] || rm -f "$1"
    fi
    return 0
}

# Removes directories left empty, deepest first.
prune() {
    [ $DRY -eq 1 ] && return 0
    local d
    for d in "$@"; do
        [ -d "$d" ] && rmdir --ignore-fail-on-non-empty "$d"
    done
    return 0
}

# put_key DEST: a fresh MAVLink 2 signing key (32 random bytes), readable
# by the stack's user only, unless there is one already (docs/deployment.md,
# "MAVLink 2 signing"). PX4 must be given the same key once.
put_key() {
    if [ -e "$1" ] || [ -L "$1" ]; then
        echo "keep $1"
        return 0
    fi
    echo "file $1"
    [ $DRY -eq 1 ] && return 0
    mkdir -p "$(dirname "$1")"
    (umask 077 && head -c 32 /dev/urandom >"$1")
    chmod 0600 "$1"
    if [ $SYSTEM -eq 1 ]; then chown "$USER_NAME:$USER_NAME" "$1"; fi
    return 0
}

run() {
    echo "run $*"
    [ $DRY -eq 1 ] || "$@"
}

install_stack() {
    local b s a
    for b in "${BINARIES[@]}"; do
        [ -x "$BIN_SRC/$b" ] || die "no executable $BIN_SRC/$b: build it first (see docs/deployment.md, "Build and install") or pass --bin-dir"
    done
    [ $DRY -eq 1 ] && echo "# dry run: nothing is written"

    if [ $SYSTEM -eq 1 ] && ! getent passwd "$USER_NAME" >/dev/null; then
        echo "user $USER_NAME"
        if [ $DRY -eq 0 ]; then
            useradd --system --user-group --no-create-home --home-dir /nonexistent \
                --shell /usr/sbin/nologin --comment "UAM flight stack" "$USER_NAME"
            if getent group dialout >/dev/null; then usermod -a -G dialout "$USER_NAME"; fi
        fi
    fi

    for b in "${BINARIES[@]}"; do
        put "$BIN_SRC/$b" "$BIN_DIR/$b" 0755
    done
    for s in "${SERVICES[@]}"; do
        put "$SRC_DIR/$s.service" "$UNIT_DIR/$s.service" 0644 rewrite
    done
    for s in "${OPTIONAL[@]}"; do
        if [ -x "$BIN_SRC/$s" ]; then
            put "$BIN_SRC/$s" "$BIN_DIR/$s" 0755
            put "$SRC_DIR/$s.service" "$UNIT_DIR/$s.service" 0644 rewrite
        else
            echo "# $s not built: skipped (optional)"
        fi
    done
    put "$SRC_DIR/uam.target" "$UNIT_DIR/uam.target" 0644
    put "$SRC_DIR/uam-failure@.service" "$UNIT_DIR/uam-failure@.service" 0644

    put_config "$SRC_DIR/uam.env" "$UAM_ETC/uam.env" 0644 rewrite
    for a in "$REPO_DIR"/hardware-config/airframes/*.toml; do
        put_config "$a" "$UAM_ETC/airframes/$(basename "$a")" 0644
    done
    put_config "$SRC_DIR/uam-rt.conf" "$UAM_ETC/uam-rt.conf" 0644 rewrite
    put_config "$SRC_DIR/uam-arm-driver-device.conf" "$UAM_ETC/uam-arm-driver-device.conf" 0644
    link "$UNIT_DIR/uam-arm-driver.service.d/device.conf" "$UAM_ETC/uam-arm-driver-device.conf"
    put_config "$SRC_DIR/iceoryx2.toml" "$IOX_ETC/iceoryx2.toml" 0644
    put_key "$UAM_ETC/mavlink.key"
    put "$SRC_DIR/99-uam-serial.rules" "$UDEV_DIR/99-uam-serial.rules" 0644
    put "$SRC_DIR/uam-tmpfiles.conf" "$TMPFILES_DIR/uam.conf" 0644
    if [ $RT -eq 1 ]; then
        for s in "${RT_SERVICES[@]}"; do
            link "$UNIT_DIR/$s.service.d/uam-rt.conf" "$UAM_ETC/uam-rt.conf"
        done
    fi

    if [ $SYSTEM -eq 1 ]; then
        run systemd-tmpfiles --create "$TMPFILES_DIR/uam.conf"
        if command -v udevadm >/dev/null; then
            run udevadm control --reload
            run udevadm trigger --subsystem-match=tty
        fi
        [ $HAVE_SYSTEMD -eq 1 ] && run systemctl daemon-reload
        echo "# give PX4 the signing key once, disarmed, over USB: uam mavlink setup-signing --url serial:/dev/ttyACM0:57600 --key $UAM_ETC/mavlink.key"
        echo "# start now and at every boot: systemctl enable --now uam.target"
    fi
    return 0
}

uninstall_stack() {
    local b s
    [ $DRY -eq 1 ] && echo "# dry run: nothing is removed"
    if [ $SYSTEM -eq 1 ] && [ $HAVE_SYSTEMD -eq 1 ]; then
        run systemctl disable --now uam.target "${SERVICES[@]/%/.service}"
        for s in "${OPTIONAL[@]}"; do
            if [ -e "$UNIT_DIR/$s.service" ]; then run systemctl disable --now "$s.service"; fi
        done
    fi
    for b in "${BINARIES[@]}"; do remove "$BIN_DIR/$b"; done
    for s in "${OPTIONAL[@]}"; do
        if [ -e "$BIN_DIR/$s" ] || [ -e "$UNIT_DIR/$s.service" ]; then
            remove "$BIN_DIR/$s"
            remove "$UNIT_DIR/$s.service"
        fi
    done
    for s in "${SERVICES[@]}"; do
        remove "$UNIT_DIR/$s.service"
        remove "$UNIT_DIR/$s.service.d/uam-rt.conf"
    done
    remove "$UNIT_DIR/uam.target"
    remove "$UNIT_DIR/uam-failure@.service"
    remove "$UNIT_DIR/uam-arm-driver.service.d/device.conf"
    remove "$UDEV_DIR/99-uam-serial.rules"
    remove "$TMPFILES_DIR/uam.conf"
    if [ $PURGE -eq 1 ]; then
        remove "$UAM_ETC/uam.env"
        remove "$UAM_ETC/uam-rt.conf"
        remove "$UAM_ETC/uam-arm-driver-device.conf"
        remove "$UAM_ETC/mavlink.key"
        for a in "$REPO_DIR"/hardware-config/airframes/*.toml; do
            remove "$UAM_ETC/airframes/$(basename "$a")"
        done
        # Another iceoryx2 application may use an edited file: remove ours only.
        if cmp -s "$SRC_DIR/iceoryx2.toml" "$IOX_ETC/iceoryx2.toml"; then
            remove "$IOX_ETC/iceoryx2.toml"
        elif [ -e "$IOX_ETC/iceoryx2.toml" ]; then
            echo "keep $IOX_ETC/iceoryx2.toml"
        fi
        if [ $SYSTEM -eq 1 ] && getent passwd "$USER_NAME" >/dev/null; then
            echo "user $USER_NAME (remove)"
            [ $DRY -eq 1 ] || userdel "$USER_NAME"
        fi
    else
        local c
        for c in "$UAM_ETC/uam.env" "$UAM_ETC/uam-rt.conf" "$UAM_ETC/uam-arm-driver-device.conf" "$UAM_ETC/mavlink.key" "$IOX_ETC/iceoryx2.toml"; do
            if [ -e "$c" ]; then echo "keep $c"; fi
        done
    fi
    for s in "${SERVICES[@]}"; do prune "$UNIT_DIR/$s.service.d"; done
    prune "$UAM_ETC/airframes" "$UAM_ETC" "$IOX_ETC"
    if [ $SYSTEM -eq 0 ]; then
        prune "$UNIT_DIR" "$ETC/systemd" "$UDEV_DIR" "$ETC/udev" "$TMPFILES_DIR" "$BIN_DIR" "$ETC" "$PREFIX"
    fi
    if [ $SYSTEM -eq 1 ]; then
        if command -v udevadm >/dev/null; then run udevadm control --reload; fi
        [ $HAVE_SYSTEMD -eq 1 ] && run systemctl daemon-reload
    fi
    return 0
}

if [ $UNINSTALL -eq 1 ]; then
    uninstall_stack
else
    install_stack
fi
