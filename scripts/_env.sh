# shellcheck shell=bash
# Copyright 2026 The kobuki_mrac authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

# Development environment for kobuki_mrac. Source it (do not run it):
#
#     source scripts/_env.sh || exit 1
#
# - creates <checkout>/.venv with `python3 -m venv` when missing (python3.11 preferred: the ROS 2
#   Jazzy wheels are built for CPython 3.11; KOBUKI_MRAC_PYTHON=/path/to/python overrides),
# - installs scripts/requirements.txt and the package itself (editable, --no-deps); this is
#   skipped while .venv/.kobuki_mrac_stamp matches the hash of the inputs, so reruns are fast,
# - puts .venv/bin first on PATH and exports the ROS / matplotlib settings below.
# Quiet on success; on failure prints what failed and returns non-zero.

# _kobuki_mrac_pip VENV LOG ARGS...: quiet `pip install ARGS` into VENV, appending to LOG.
_kobuki_mrac_pip() {
    local venv="$1" log="$2"
    shift 2
    if ! PIP_NO_INPUT=1 "${venv}/bin/python" -m pip install -q "$@" >>"${log}" 2>&1; then
        echo "_env.sh: 'pip install $*' failed in ${venv}; its output:" >&2
        tail -n 40 "${log}" >&2
        echo "_env.sh: full log: ${log}" >&2
        return 1
    fi
}

# _kobuki_mrac_setup ROOT: create ROOT/.venv if needed and install into it unless the stamp
# is current. Called with the checkout's lock held.
_kobuki_mrac_setup() {
    local root="$1" venv py cand stamp want log
    venv="${root}/.venv"
    stamp="${venv}/.kobuki_mrac_stamp"
    log="${venv}/.kobuki_mrac_install.log"

    # A venv whose interpreter no longer runs (moved checkout, removed Python) is rebuilt.
    if [ -e "${venv}" ] && ! "${venv}/bin/python" -c '' >/dev/null 2>&1; then
        echo "_env.sh: ${venv} is not a working virtualenv; recreating it" >&2
        rm -rf "${venv}" || return 1
    fi

    if [ ! -e "${venv}/bin/python" ]; then
        py=''
        for cand in "${KOBUKI_MRAC_PYTHON:-}" python3.11 python3; do
            [ -n "${cand}" ] || continue
            if "${cand}" -c '' >/dev/null 2>&1; then
                py="${cand}"
                break
            fi
        done
        if [ -z "${py}" ]; then
            echo '_env.sh: no working python3 found (install Python 3.11)' >&2
            return 1
        fi
        if ! "${py}" -c 'import sys; sys.exit(sys.version_info < (3, 10))'; then
            echo "_env.sh: $("${py}" -V 2>&1) (${py}) is too old: Python >= 3.10 is needed" \
                 '(3.11 for the ROS 2 wheels)' >&2
            return 1
        fi
        if ! "${py}" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
            echo "_env.sh: warning: using $("${py}" -V 2>&1); the ROS 2 wheels need 3.11," \
                 'so the ROS tests will be skipped' >&2
        fi
        if ! "${py}" -m venv "${venv}"; then
            echo "_env.sh: '${py} -m venv ${venv}' failed (Debian/Ubuntu: apt-get install" \
                 'python3-venv)' >&2
            rm -rf "${venv}"
            return 1
        fi
    fi

    want="$(cat "${root}/scripts/requirements.txt" "${root}/setup.py" "${root}/setup.cfg" \
            "${root}/scripts/_env.sh" | sha256sum | cut -d' ' -f1)-$("${venv}/bin/python" -V 2>&1)"
    if [ "$(cat "${stamp}" 2>/dev/null)" = "${want}" ]; then
        return 0
    fi
    rm -f "${stamp}"
    : >"${log}"
    if ! PIP_NO_INPUT=1 "${venv}/bin/python" -m pip install -q --upgrade pip \
         >>"${log}" 2>&1; then
        echo '_env.sh: warning: could not upgrade pip; going on with the one in .venv' >&2
    fi
    _kobuki_mrac_pip "${venv}" "${log}" -r "${root}/scripts/requirements.txt" || return 1
    _kobuki_mrac_pip "${venv}" "${log}" --no-deps --no-build-isolation -e "${root}" || return 1
    # colcon crawls the checkout for packages: the venv's ROS wheels ship package.xml files
    : >"${venv}/COLCON_IGNORE"
    echo "${want}" >"${stamp}"
}

_kobuki_mrac_env() {
    local root lock_fd='' rc=0
    root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)" || return 1
    # Serialise runs on one checkout while the venv is checked / created / installed, so that
    # parallel first runs do not install into a half-made venv.
    if command -v flock >/dev/null 2>&1 && exec {lock_fd}<"${root}/scripts"; then
        flock "${lock_fd}"
    fi
    _kobuki_mrac_setup "${root}" || rc=$?
    [ -z "${lock_fd}" ] || exec {lock_fd}<&-
    [ "${rc}" -eq 0 ] || return "${rc}"

    local venv="${root}/.venv"
    export VIRTUAL_ENV="${venv}"
    export PATH="${venv}/bin:${PATH}"
    unset PYTHONHOME
    export KOBUKI_MRAC_ROOT="${root}"
    export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
    # One DDS domain per run (1..101 keeps Fast DDS ports below the ephemeral range), so that
    # parallel runs on one machine do not see each other's topics (the test suite reserves its
    # own in test/conftest.py and avoids this one).
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( $$ % 101 + 1 ))}"
    # Jazzy: ROS_AUTOMATIC_DISCOVERY_RANGE replaces ROS_LOCALHOST_ONLY (which would only add a
    # deprecation warning to every node's log and override this), so the latter is not set.
    export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
    export MPLBACKEND="${MPLBACKEND:-Agg}"
    return 0
}

_kobuki_mrac_env_rc=0
_kobuki_mrac_env || _kobuki_mrac_env_rc=$?
unset -f _kobuki_mrac_env _kobuki_mrac_setup _kobuki_mrac_pip
return "${_kobuki_mrac_env_rc}" 2>/dev/null || exit "${_kobuki_mrac_env_rc}"
