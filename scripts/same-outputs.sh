#!/usr/bin/env bash
# Do two railmill binaries give the same outputs? Runs a fixed set of CLI commands with each
# and compares stdout, stderr, the exit status and every file a command writes, byte for byte,
# after removing wall-time fields. Exits 1 at the first difference and names it.
#
#   scripts/same-outputs.sh OLD_BIN NEW_BIN            # the quick set (about 6 min on 2 busy cores)
#   FULL=1 scripts/same-outputs.sh OLD_BIN NEW_BIN     # also `reproduce` on the default 3 seeds
#   KEEP_GOING=1 scripts/same-outputs.sh OLD_BIN NEW_BIN  # run them all, list every difference
#   FROM=27 scripts/same-outputs.sh OLD_BIN NEW_BIN    # start at the 28th command (0-based index)
#
# What is compared:
#   - `--json reproduce --no-figures --seeds 2` (the quick set; FULL=1 adds the default 3 held-out
#     seeds with figures): stdout, report.md, metrics.csv, the traces; wall time removed;
#   - `simulate --out` on both paper scenarios with their default controller and one more:
#     summary.json, metrics.csv, the trace CSV and MCAP, the figures;
#   - `bench robot|control|sim --json`: the keys only (the figures are timings);
#   - `control show`, `presets list|print`, `scenarios`, `robot show|fk|jacobian|rnea|aba|ik`,
#     `rail show`, `process forces`, in text and JSON;
#   - the error message and exit status of bad inputs (unknown preset, out-of-range value,
#     unknown controller, a bad cell file), which name the key and the allowed range.
# Wall time and the build's git revision: JSON keys named wall_s / *_wall_* / git_revision are
# dropped; in text, "<number> s wall" becomes
# "<T> s wall". Both binaries are copied under the same file name, so usage lines agree.
set -euo pipefail

if [[ $# -ne 2 ]]; then
    echo "usage: $0 OLD_BIN NEW_BIN" >&2
    exit 2
fi
work=$(mktemp -d /tmp/same-outputs.XXXXXX)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/old" "$work/new"
cp "$1" "$work/old/railmill"
cp "$2" "$work/new/railmill"

# The commands, one a line; `{out}` is an output directory of the command's own.
commands=(
    "presets list"
    "presets print robot/paper-7dof"
    "presets print cell/loopback-emulators"
    "presets print controller/paper"
    "scenarios"
    "--json scenarios"
    "control show"
    "control show --controller fdafc"
    "--json control show --params tuned-fdafc"
    "robot show"
    "--json robot show"
    "robot fk"
    "--json robot jacobian"
    "--json robot rnea"
    "--json robot aba"
    "--json robot ik --xyz 0.05,0.02,0.01"
    "robot ik --xyz 0.05,0.02,0.01"
    "rail show"
    "--json rail show --rail paper-experiment --step-mm 50"
    "--json rail show --scenario paper-sim --step-mm 200"
    "rail show --scenario paper-experiment --at 400"
    "process forces"
    "--json process forces --rail paper-sim --seeds 2"
    "--json simulate --scenario paper-sim --out {out}"
    "--json simulate --scenario paper-sim --controller pi-admittance --out {out}"
    "--json simulate --scenario paper-experiment --out {out}"
    "simulate --scenario paper-experiment --controller impedance"
    "--json reproduce --no-figures --seeds 2 --out {out}"
    "bench@--json bench robot --samples 3 --iters 10"
    "bench@--json bench control --samples 3 --cycles 10"
    "bench@--json bench sim --runs 1"
    # bad inputs: the message and the exit status
    "simulate --scenario no-such-scenario"
    "simulate --controller no-such-controller"
    "control show --params no-such-preset"
    "rail show --at -5"
    "rail show --step-mm 0"
    "process forces --dt-ms 11"
    "robot fk --q 1,2,3"
    "presets print no/such"
    "robot ik --xyz 0.9,0.1,0.6"
    "reproduce --seeds 1"
    "simulate --scenario {bad_scenario}"
    "run {bad_cell}"
    "run {no_rail_cell}"
)
if [[ "${FULL:-0}" == 1 ]]; then
    commands+=("--json reproduce --out {out}")
fi

# bad input files, the same for both binaries
cat > "$work/bad-scenario.toml" <<'EOF'
name = "bad"
[control]
rate_hz = -3.0
EOF
"$work/old/railmill" presets print cell/loopback-emulators |
    sed 's/^period_s = 0.004 /period_s = -1.0 /' > "$work/bad-cell.toml"
"$work/old/railmill" presets print cell/loopback-emulators |
    awk '/^\[rail\]/{skip=1; next} /^\[/{skip=0} !skip' > "$work/no-rail-cell.toml"

# Drop wall-time fields from a JSON file in place (not JSON: left as it is).
strip_wall_json() {
    local f=$1
    if jq -e . "$f" > /dev/null 2>&1; then
        jq -S 'walk(if type == "object" then with_entries(select(.key | test("(^|_)wall(_|$)|^git_revision$") | not)) else . end)' \
            "$f" > "$f.tmp" && mv "$f.tmp" "$f"
    fi
}
strip_wall_text() {
    sed -E -i 's/[0-9]+(\.[0-9]+)? s wall/<T> s wall/g' "$1"
}
# A JSON file's keys (every path), for the bench commands.
keys_only() {
    jq -c '[paths | map(tostring) | join(".")]' "$1" > "$1.tmp" && mv "$1.tmp" "$1"
}

run_one() { # side index mode cmd
    local side=$1 i=$2 mode=$3 cmd=$4
    local dir="$work/$side/$i"
    mkdir -p "$dir/cwd"
    cmd=${cmd//\{out\}/out}
    cmd=${cmd//\{bad_scenario\}/$work/bad-scenario.toml}
    cmd=${cmd//\{bad_cell\}/$work/bad-cell.toml}
    cmd=${cmd//\{no_rail_cell\}/$work/no-rail-cell.toml}
    local rc=0
    (cd "$dir/cwd" && read -ra argv <<< "$cmd" && exec "$work/$side/railmill" "${argv[@]}") \
        > "$dir/stdout" 2> "$dir/stderr" || rc=$?
    echo "$rc" > "$dir/status"
    # the binary's path appears in no output: it is the same file name on both sides
    if [[ "$mode" == bench ]]; then
        keys_only "$dir/stdout"
    else
        strip_wall_json "$dir/stdout"
        strip_wall_text "$dir/stdout"
    fi
    strip_wall_text "$dir/stderr"
    if [[ -d "$dir/cwd/out" ]]; then
        while IFS= read -r -d '' f; do
            case "$f" in
                *.json) strip_wall_json "$f" ;;
                *.md | *.txt) strip_wall_text "$f" ;;
            esac
        done < <(find "$dir/cwd/out" -type f -print0)
    fi
}

n=0
different=0
for entry in "${commands[@]}"; do
    mode=plain
    cmd=$entry
    if [[ "$entry" == bench@* ]]; then
        mode=bench
        cmd=${entry#bench@}
    fi
    if [[ $n -lt ${FROM:-0} ]]; then
        n=$((n + 1))
        continue
    fi
    run_one old "$n" "$mode" "$cmd"
    run_one new "$n" "$mode" "$cmd"
    if ! diff -r "$work/old/$n" "$work/new/$n" > "$work/diff" 2>&1; then
        echo "DIFFERENT: railmill $cmd" >&2
        head -n 40 "$work/diff" >&2
        if [[ "${KEEP_GOING:-0}" != 1 ]]; then
            exit 1
        fi
        different=$((different + 1))
    else
        echo "same  ($(cat "$work/old/$n/status"))  railmill $cmd"
    fi
    n=$((n + 1))
done
if [[ $different -gt 0 ]]; then
    echo "$different of $n commands give different outputs" >&2
    exit 1
fi
echo "all $n commands give the same outputs"
