#!/usr/bin/env bash
# colcon build of the flexbeam packages without ROS, a check of the installed tree, colcon test.
#
# colcon comes from PyPI (colcon-core, colcon-ros, colcon-python-setup-py,
# colcon-common-extensions, setuptools<80: colcon-core pins it, and setuptools 80 breaks
# --symlink-install) into a throwaway venv, with the packages' Python dependencies (colcon
# installs none; `colcon test` and the smoke run import them). Everything is built in a
# throwaway directory; the repository is not touched. Environment:
#   COLCON_VENV=DIR  use this venv (colcon, numpy, scipy, pyyaml, rosbags, pytest) instead of
#                    creating one
#   KEEP_WORK=1      keep the build directory and print its path
# Exit status: 0 when every check passed; the first failing check ends the script with 1.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
work=$(mktemp -d "${TMPDIR:-/tmp}/flexbeam-colcon.XXXXXX")
if [[ "${KEEP_WORK:-0}" == 1 ]]; then
    echo "build directory: $work"
else
    trap 'rm -rf "$work"' EXIT
fi

packages=(flexbeam_msgs_py flexbeam_sim flexbeam_observer flexbeam_controller flexbeam_bringup)
# package:executable, as `ros2 run PACKAGE EXECUTABLE` finds them (lib/<pkg>/<exe>).
executables=(flexbeam_sim:plant flexbeam_observer:observer flexbeam_controller:controller
             flexbeam_controller:observer_controller
             flexbeam_bringup:flexbeam)
# Installed data files that `ros2 launch` and the nodes need.
data_files=(
    flexbeam_sim/launch/sil.launch.py
    flexbeam_sim/urdf/flexbeam.urdf
    flexbeam_observer/launch/hardware.launch.py
    flexbeam_msgs_py/config/paper.yaml
    flexbeam_msgs_py/config/realistic.yaml
)
# The params-file presets: installed by flexbeam_msgs_py only (share/ and package data).
presets=(paper realistic)

failures=0
fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }
ok() { echo "ok: $*"; }

if [[ -n "${COLCON_VENV:-}" ]]; then
    venv=$COLCON_VENV
else
    venv=$work/venv
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet colcon-core colcon-ros colcon-python-setup-py \
        colcon-common-extensions 'setuptools<80' numpy scipy pyyaml rosbags pytest
fi
colcon=("$venv/bin/python" -m colcon)
"${colcon[@]}" --help >/dev/null || { echo "FAIL: no colcon in $venv" >&2; exit 1; }
ok "colcon $("$venv/bin/pip" show colcon-core 2>/dev/null | sed -n 's/^Version: //p')"

# colcon must see exactly the five packages, from src/ and from the repository root (a user
# cloning the repository into a workspace's src/ builds from above it).
expected=$(printf '%s\n' "${packages[@]}" | sort)
for base in src .; do
    found=$(cd "$repo" && "${colcon[@]}" list --names-only --base-paths "$base" | sort)
    if [[ "$found" == "$expected" ]]; then
        ok "colcon list --base-paths $base: ${packages[*]}"
    else
        fail "colcon list --base-paths $base gives [$(echo $found)], expected [$(echo $expected)]"
    fi
done

build() {  # build LOG_NAME [extra colcon build options]
    local name=$1; shift
    (cd "$repo" && "${colcon[@]}" --log-base "$work/log-$name" build --base-paths src \
        --build-base "$work/build-$name" --install-base "$work/install-$name" "$@") \
        >"$work/build-$name.txt" 2>&1
}

if build plain; then ok 'colcon build'; else
    tail -n 40 "$work/build-plain.txt" >&2; echo 'FAIL: colcon build' >&2; exit 1; fi
if build symlink --symlink-install; then ok 'colcon build --symlink-install'; else
    tail -n 20 "$work/build-symlink.txt" >&2; fail 'colcon build --symlink-install'; fi

install=$work/install-plain
for pkg in "${packages[@]}"; do
    prefix=$install/$pkg
    [[ -f $prefix/share/$pkg/package.xml ]] || fail "$pkg: share/$pkg/package.xml missing"
    [[ -f $prefix/share/ament_index/resource_index/packages/$pkg ]] ||
        fail "$pkg: ament index marker share/ament_index/resource_index/packages/$pkg missing"
    [[ -f $prefix/share/colcon-core/packages/$pkg ]] ||
        fail "$pkg: share/colcon-core/packages/$pkg missing"
    compgen -G "$prefix/lib/python3*/site-packages/$pkg/__init__.py" >/dev/null ||
        fail "$pkg: python package not installed under lib/python3*/site-packages"
done
ok 'package.xml, ament index and colcon markers, python packages'

for entry in "${executables[@]}"; do
    pkg=${entry%%:*}; exe=${entry##*:}
    path=$install/$pkg/lib/$pkg/$exe
    if [[ -x $path ]]; then ok "lib/$pkg/$exe"; else fail "$pkg: executable lib/$pkg/$exe missing"; fi
    [[ ! -e $install/$pkg/bin/$exe ]] || fail "$pkg: $exe installed to bin/ (setup.cfg not honoured)"
done

for file in "${data_files[@]}"; do
    pkg=${file%%/*}
    if [[ -f $install/$pkg/share/$file ]]; then ok "share/$file"; else fail "share/$file missing"; fi
done

# The presets: real files (not links into the source tree), byte-equal to their one source,
# as package data beside the module too (importlib.resources without ROS), and no other
# package installs a config/.
for name in "${presets[@]}"; do
    source=$repo/src/flexbeam_msgs_py/flexbeam_msgs_py/config/$name.yaml
    for copy in "$install/flexbeam_msgs_py/share/flexbeam_msgs_py/config/$name.yaml" \
            "$install"/flexbeam_msgs_py/lib/python3*/site-packages/flexbeam_msgs_py/config/$name.yaml; do
        if [[ -f $copy && ! -L $copy ]] && cmp -s "$copy" "$source"; then
            ok "${copy#"$install"/}"
        else
            fail "${copy#"$install"/}: missing, a symlink or not equal to its source"
        fi
    done
done
links=$(find "$install" -type l -lname "$repo/*" | head -n 5)
[[ -z $links ]] || fail "links into the source tree in a plain install: $links"
others=$(find "$install" -path '*/share/*/config' -not -path '*/share/flexbeam_msgs_py/config')
[[ -z $others ]] || fail "config/ installed by another package: $others"

# Smoke run: each installed node executable starts, declares its parameters from the installed
# params file and shuts down cleanly, against the rclpy test double (no ROS here).
python=$venv/bin/python
if "$python" -c 'import numpy, scipy, yaml, rosbags' 2>/dev/null; then
    site=$(printf '%s:' "$install"/*/lib/python3*/site-packages)
    for entry in "${executables[@]:0:4}"; do  # the node executables
        pkg=${entry%%:*}; exe=${entry##*:}
        params=$install/flexbeam_msgs_py/share/flexbeam_msgs_py/config/paper.yaml
        if PYTHONPATH="$repo/tests/nodes/rclpy_double:$site" "$python" \
            "$install/$pkg/lib/$pkg/$exe" --ros-args --params-file "$params" \
            >"$work/run-$exe.txt" 2>&1; then
            ok "lib/$pkg/$exe runs (rclpy test double)"
        else
            tail -n 20 "$work/run-$exe.txt" >&2; fail "lib/$pkg/$exe exits non-zero"
        fi
    done
else
    fail "$venv lacks numpy/scipy/pyyaml/rosbags: no smoke run of the executables"
fi

if (cd "$repo" && "${colcon[@]}" --log-base "$work/log-test" test --base-paths src \
        --build-base "$work/build-plain" --install-base "$install" \
        --test-result-base "$work/test-results") >"$work/test.txt" 2>&1; then
    ok 'colcon test'
else
    tail -n 40 "$work/test.txt" >&2; fail 'colcon test'
fi
if "${colcon[@]}" test-result --test-result-base "$work/test-results" --verbose \
        >"$work/test-result.txt" 2>&1; then
    ok "colcon test-result: $(tail -n 1 "$work/test-result.txt")"
else
    cat "$work/test-result.txt" >&2; fail 'colcon test-result reports failures'
fi

if ((failures)); then
    echo "$failures check(s) failed" >&2
    exit 1
fi
echo 'all colcon checks passed'
