# Helpers for HIL scenarios. Source it first thing in a scenario:
#
#     #!/bin/sh
#     . "$HIL_LIB"
#
# POSIX sh only: the same scenario runs under busybox ash in the VM and under
# the host's /bin/sh natively. See tests/hil/README.md for the contract.
#
# Every timeout below is wall-clock seconds (fractions allowed). The VM runs
# code ~10x slower than natively, so pick them generously; never use them as
# an assertion about real-time behaviour (assert frame counts or simulated
# time instead).

set -u

: "${HIL_IFACE:=vcan0}"
: "${HIL_OUT:=$(pwd)}"
: "${HIL_SLOWDOWN:=1}"
: "${HIL_POLL:=0.1}"

# Log a line on stderr (ends up in the scenario's output.log).
hil_log() {
    printf '[%s] %s\n' "$(date +%H:%M:%S)" "$*" >&2
}

# Fail the scenario with a message.
hil_fail() {
    printf 'HIL FAIL: %s\n' "$*" >&2
    exit 1
}

# Skip the scenario (exit 77): only for a missing optional prerequisite, never
# to hide a failure. `tests/hil/run --strict` turns skips into failures.
hil_skip() {
    printf 'HIL SKIP: %s\n' "$*" >&2
    exit 77
}

# Fail unless every named command is on PATH.
hil_need() {
    for _hil_c in "$@"; do
        command -v "$_hil_c" >/dev/null 2>&1 || hil_fail "required command '$_hil_c' not on PATH ($PATH)"
    done
}

# hil_bg NAME CMD [ARGS...]: start CMD in the background with stdout+stderr
# going to $HIL_OUT/NAME.log. Its pid goes into $HIL_OUT/NAME.pid and $HIL_PID.
# Must be called from the scenario's own shell (not inside $(...) or a pipe),
# so that hil_wait_exit can collect the exit code.
hil_bg() {
    _hil_name=$1
    shift
    # Create the log here, not in the child: a hil_wait_line right after must find it.
    : >"$HIL_OUT/$_hil_name.log"
    "$@" >>"$HIL_OUT/$_hil_name.log" 2>&1 </dev/null &
    HIL_PID=$!
    echo "$HIL_PID" >"$HIL_OUT/$_hil_name.pid"
    hil_log "started $_hil_name (pid $HIL_PID): $*"
}

# hil_pid NAME|PID: print the pid of a process started with hil_bg.
hil_pid() {
    case $1 in
        *[!0-9]*) cat "$HIL_OUT/$1.pid" 2>/dev/null || hil_fail "no process named '$1' was started with hil_bg" ;;
        *) echo "$1" ;;
    esac
}

# hil_alive NAME|PID: true while the process exists (and is not a zombie).
hil_alive() {
    _hil_p=$(hil_pid "$1")
    kill -0 "$_hil_p" 2>/dev/null || return 1
    # A dead child stays a zombie until waited for: treat it as gone.
    if [ -r "/proc/$_hil_p/stat" ]; then
        _hil_state=$(sed 's/^.*) \(.\).*$/\1/' "/proc/$_hil_p/stat" 2>/dev/null)
        [ "$_hil_state" != Z ] || return 1
    fi
    return 0
}

# hil_kill NAME|PID [SIGNAL]: send SIGNAL (default TERM; e.g. KILL, INT).
hil_kill() {
    _hil_p=$(hil_pid "$1")
    hil_log "kill -${2:-TERM} $1 (pid $_hil_p)"
    kill "-${2:-TERM}" "$_hil_p" 2>/dev/null || hil_log "kill: $1 (pid $_hil_p) already gone"
}

# hil_wait_exit NAME|PID TIMEOUT: wait until the process exits; sets HIL_RC to
# its exit status (128+N if killed by signal N). Returns 1 on timeout (the
# process keeps running; HIL_RC is then empty).
hil_wait_exit() {
    _hil_p=$(hil_pid "$1")
    _hil_deadline=$(hil__deadline "$2")
    HIL_RC=
    while hil_alive "$_hil_p"; do
        hil__expired "$_hil_deadline" && return 1
        sleep "$HIL_POLL"
    done
    wait "$_hil_p" 2>/dev/null
    HIL_RC=$?
    return 0
}

# hil_expect_exit NAME|PID CODE TIMEOUT: fail unless the process exits with CODE
# within TIMEOUT seconds.
hil_expect_exit() {
    hil_wait_exit "$1" "$3" || hil_fail "$1 did not exit within $3 s"
    [ "$HIL_RC" = "$2" ] || hil_fail "$1 exited with status $HIL_RC, expected $2 (log: $(hil__logname "$1"))"
    hil_log "$1 exited with status $HIL_RC as expected"
}

# hil_wait_file PATH TIMEOUT: wait until PATH exists and is non-empty.
hil_wait_file() {
    _hil_deadline=$(hil__deadline "$2")
    while [ ! -s "$1" ]; do
        hil__expired "$_hil_deadline" && hil_fail "file $1 did not appear within $2 s"
        sleep "$HIL_POLL"
    done
}

# hil_wait_line FILE|NAME ERE TIMEOUT: wait until a line of FILE (or of the log
# of process NAME) matches the extended regex ERE; prints the first match.
hil_wait_line() {
    _hil_deadline=$(hil__deadline "$3")
    while :; do
        # A background process's NAME (it has a pid file) means its log; resolved on
        # every poll, so a log that appears late is still found.
        _hil_f=$1
        if [ ! -e "$_hil_f" ] && { [ -e "$HIL_OUT/$1.pid" ] || [ -e "$HIL_OUT/$1.log" ]; }; then
            _hil_f=$HIL_OUT/$1.log
        fi
        if [ -e "$_hil_f" ] && grep -E -m 1 -- "$2" "$_hil_f"; then
            return 0
        fi
        hil__expired "$_hil_deadline" && hil_fail "no line matching /$2/ in $_hil_f within $3 s"
        sleep "$HIL_POLL"
    done
}

# hil_candump_start [NAME]: capture every frame on $HIL_IFACE in candump log
# format (`candump -L`) into $HIL_OUT/NAME.log (default NAME: candump).
# Waits until candump has its socket bound, so no early frame is missed.
hil_candump_start() {
    hil_need candump
    _hil_cd=${1:-candump}
    _hil_before=$(hil__can_receivers)
    hil_bg "$_hil_cd" candump -L "$HIL_IFACE"
    # candump prints no "ready" line: wait until the kernel lists one more CAN
    # receiver on the interface than before (its socket is bound).
    _hil_deadline=$(hil__deadline 30)
    while [ "$(hil__can_receivers)" -le "$_hil_before" ]; do
        hil_alive "$HIL_PID" || hil_fail "candump exited at start: $(cat "$HIL_OUT/$_hil_cd.log")"
        hil__expired "$_hil_deadline" && hil_fail "candump did not open its socket within 30 s"
        sleep "$HIL_POLL"
    done
}

# hil_candump_stop [NAME]: stop the capture started by hil_candump_start and
# wait for it to flush. Prints the number of frames captured.
hil_candump_stop() {
    _hil_cd=${1:-candump}
    hil_kill "$_hil_cd" INT
    hil_wait_exit "$_hil_cd" 30 || { hil_kill "$_hil_cd" KILL; hil_fail "candump did not stop within 30 s"; }
    wc -l <"$HIL_OUT/$_hil_cd.log" | tr -d ' '
}

# hil_assert_eq ACTUAL EXPECTED WHAT
# hil_check FILE MESSAGE COMMAND...: runs COMMAND with its output in FILE (and shown),
# failing the scenario with MESSAGE and the output if COMMAND fails. (A pipe into tee
# would report tee's exit status and hide the command's.)
hil_check() {
    _f=$1
    _m=$2
    shift 2
    _rc=0
    "$@" >"$_f" 2>&1 || _rc=$?
    cat "$_f"
    [ "$_rc" = 0 ] || hil_fail "$_m: $(cat "$_f")"
}

hil_assert_eq() {
    [ "$1" = "$2" ] || hil_fail "$3: got '$1', expected '$2'"
}

# hil_assert_ge ACTUAL MIN WHAT (integers)
hil_assert_ge() {
    [ "$1" -ge "$2" ] 2>/dev/null || hil_fail "$3: got '$1', expected >= $2"
}

# hil_assert_le ACTUAL MAX WHAT (integers)
hil_assert_le() {
    [ "$1" -le "$2" ] 2>/dev/null || hil_fail "$3: got '$1', expected <= $2"
}

# hil_assert_grep FILE ERE WHAT: fail unless a line of FILE matches ERE.
hil_assert_grep() {
    grep -E -q -- "$2" "$1" || hil_fail "$3: no line matching /$2/ in $1"
}

# hil_refute_grep FILE ERE WHAT: fail if a line of FILE matches ERE.
hil_refute_grep() {
    if grep -E -q -- "$2" "$1"; then
        hil_fail "$3: unexpected line matching /$2/ in $1: $(grep -E -m 1 -- "$2" "$1")"
    fi
}

# --- internals -------------------------------------------------------------

hil__now() {
    # Monotonic-enough seconds with fractions; /proc/uptime exists in the VM
    # and on every Linux host.
    cut -d' ' -f1 /proc/uptime
}

hil__deadline() {
    awk -v now="$(hil__now)" -v t="$1" 'BEGIN { printf "%.2f\n", now + t }'
}

hil__expired() {
    awk -v now="$(hil__now)" -v d="$1" 'BEGIN { exit !(now >= d) }'
}

hil__logname() {
    case $1 in
        *[!0-9]*) echo "$HIL_OUT/$1.log" ;;
        *) echo "pid $1" ;;
    esac
}

# Number of CAN receivers the kernel lists for $HIL_IFACE (all lists).
hil__can_receivers() {
    cat /proc/net/can/rcvlist_* 2>/dev/null | grep -c " $HIL_IFACE " || true
}
