# Scenario runner, shared by the VM's init (busybox ash, PID 1) and the native
# mode (host /bin/sh). Source it and call hil_run_all; it never calls `exit`
# (in the VM it runs as PID 1, whose exit would panic the kernel).
#
# Inputs (environment):
#   HIL_SCENARIO_DIR   directory of scenarios (every executable file, except
#                      *.host, README*, and names starting with . or _)
#   HIL_RESULTS_ROOT   where per-scenario directories and results.txt go
#   HIL_ONLY           space-separated scenario names to run (empty: all)
#   HIL_DEFAULT_TIMEOUT seconds per scenario unless it says `# hil-timeout: N`
#   HIL_IFACE          the vcan interface recreated before each scenario
#   HIL_MODE           vm | native
#   HIL_VERBOSE        1: print every scenario's full output on the console
#   HIL_LIB, HIL_REPO, HIL_BIN, HIL_SLOWDOWN, HIL_DATA: passed to scenarios
#
# Console protocol (parsed by tests/hil/run): one line per event,
#   HIL-BEGIN <name> timeout=<s>
#   HIL-RESULT <name> <PASS|FAIL|SKIP|TIMEOUT> rc=<n> secs=<n>
#   HIL-DONE passed=<n> failed=<n> skipped=<n>

hil__say() {
    printf '%s\n' "$*"
}

# Recreate the vcan interface so each scenario starts from a clean bus.
hil__reset_iface() {
    ip link del dev "$HIL_IFACE" >/dev/null 2>&1
    ip link add dev "$HIL_IFACE" type vcan || return 1
    # CAN netdevs default to txqueuelen 10: a burst then gives ENOBUFS at once.
    echo 1000 >"/sys/class/net/$HIL_IFACE/tx_queue_len" || return 1
    # MTU 72 = CAN FD capable (vcan's default, set explicitly anyway).
    ip link set dev "$HIL_IFACE" mtu 72 || return 1
    ip link set dev "$HIL_IFACE" up || return 1
}

# Per-scenario timeout: a `# hil-timeout: N` line in the first 20 lines.
hil__timeout_of() {
    _t=$(head -n 20 "$1" | sed -n 's/^# *hil-timeout: *\([0-9][0-9]*\).*$/\1/p' | head -n 1)
    echo "${_t:-$HIL_DEFAULT_TIMEOUT}"
}

hil__is_scenario() {
    _b=${1##*/}
    case $_b in
        .* | _* | *.host | README* | *.md | *~) return 1 ;;
    esac
    [ -f "$1" ] && [ -x "$1" ]
}

hil__selected() {
    [ -z "${HIL_ONLY:-}" ] && return 0
    for _o in $HIL_ONLY; do
        [ "$_o" = "$1" ] && return 0
    done
    return 1
}

# Kill everything a finished scenario left behind.
hil__reap() {
    kill -KILL "-$1" 2>/dev/null
    if [ "$HIL_MODE" = vm ]; then
        # In the VM nothing else runs: from PID 1, kill -1 reaches every
        # process but init itself (also ones that setsid'd away).
        kill -KILL -1 2>/dev/null
        # Let the kernel tear them down, and collect our zombies.
        sleep 0.2
        wait 2>/dev/null
        # Scenario-private shared memory/tmp state must not leak into the next.
        rm -rf /dev/shm/* /tmp/* 2>/dev/null
    fi
}

hil_run_one() {
    _scn=$1
    _name=${_scn##*/}
    _out=$HIL_RESULTS_ROOT/$_name
    rm -rf "$_out"
    mkdir -p "$_out"
    _to=$(hil__timeout_of "$_scn")
    hil__say "HIL-BEGIN $_name timeout=$_to"
    _t0=$(date +%s)
    if ! hil__reset_iface >"$_out/output.log" 2>&1; then
        echo "HIL: could not (re)create $HIL_IFACE" >>"$_out/output.log"
        _status=FAIL
        _rc=255
    else
        # setsid: the scenario leads its own process group, so the watchdog and
        # the cleanup reach its background processes too.
        (
            cd "$_out" || exit 1
            export HIL_OUT="$_out" HIL_SCENARIO="$_name" HIL_TIMEOUT="$_to"
            # setsid forks (and its parent returns at once) when the caller already
            # leads a process group, as under an interactive shell's job control:
            # then the scenario already has its own group and runs directly.
            read -r _self _comm _st _ppid _pgrp _rest </proc/self/stat
            if [ "$_self" = "$_pgrp" ]; then
                exec "$_scn"
            fi
            exec setsid "$_scn"
        ) >>"$_out/output.log" 2>&1 </dev/null &
        _pid=$!
        setsid sh -c 'sleep "$1"; touch "$2"; kill -TERM "-$3" 2>/dev/null; sleep 5; kill -KILL "-$3" 2>/dev/null' \
            hil-watchdog "$_to" "$_out/.timed-out" "$_pid" </dev/null >/dev/null 2>&1 &
        _wd=$!
        wait "$_pid"
        _rc=$?
        # The group kill misses if the watchdog has not reached setsid yet (a very
        # fast scenario): then the pid kill gets it.
        kill -KILL "-$_wd" 2>/dev/null
        kill -KILL "$_wd" 2>/dev/null
        wait "$_wd" 2>/dev/null
        if [ -e "$_out/.timed-out" ]; then
            rm -f "$_out/.timed-out"
            _status=TIMEOUT
            echo "HIL: scenario killed after its timeout of $_to s" >>"$_out/output.log"
        elif [ "$_rc" = 0 ]; then
            _status=PASS
        elif [ "$_rc" = 77 ]; then
            _status=SKIP
        else
            _status=FAIL
        fi
        hil__reap "$_pid"
    fi
    _secs=$(($(date +%s) - _t0))
    if [ "$_status" = FAIL ] || [ "$_status" = TIMEOUT ] || [ "${HIL_VERBOSE:-0}" = 1 ]; then
        if [ "${HIL_VERBOSE:-0}" = 1 ]; then
            sed "s/^/  $_name| /" "$_out/output.log"
        else
            hil__say "  --- last 40 lines of $_name/output.log ---"
            tail -n 40 "$_out/output.log" | sed "s/^/  $_name| /"
        fi
    fi
    echo "$_name $_status $_rc $_secs" >>"$HIL_RESULTS_ROOT/results.txt"
    hil__say "HIL-RESULT $_name $_status rc=$_rc secs=$_secs"
}

hil_run_all() {
    mkdir -p "$HIL_RESULTS_ROOT"
    : >"$HIL_RESULTS_ROOT/results.txt"
    export PATH="$HIL_BIN:$PATH"
    export HIL_LIB HIL_REPO HIL_BIN HIL_IFACE HIL_MODE HIL_SLOWDOWN
    [ -n "${HIL_DATA:-}" ] && export HIL_DATA
    _np=0
    _nf=0
    _ns=0
    for _s in "$HIL_SCENARIO_DIR"/*; do
        hil__is_scenario "$_s" || continue
        hil__selected "${_s##*/}" || continue
        hil_run_one "$_s"
        case $_status in
            PASS) _np=$((_np + 1)) ;;
            SKIP) _ns=$((_ns + 1)) ;;
            *) _nf=$((_nf + 1)) ;;
        esac
    done
    ip link del dev "$HIL_IFACE" >/dev/null 2>&1
    hil__say "HIL-DONE passed=$_np failed=$_nf skipped=$_ns"
}
