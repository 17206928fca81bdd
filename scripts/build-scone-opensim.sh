#!/usr/bin/env bash
# Builds the real SCONE (sconelib + sconeopensim4 + sconecmd) against the real OpenSim 4.6, so
# cpg-walk's OpenSim mode can be measured against SCONE's own engine (issue 30, docs/status/i30-scone.md).
#
# NOT run by CI: it compiles ~200 C++ files (56 min here at nice 5 on 2 cores shared with other
# builds, 03:11-04:07 UTC 2026-12-25) and needs the sources below.
#
# Sources, pinned (each from a local bare mirror when present, else from GitHub):
#   SCONE      tgeijten/scone-core 6a315db7 (V 2.4.4-RC-5), submodules xo 40de7742, spot 3bd1d7c1
#              (the commits the superproject pins; Lua, Python, Hyfydy off)
#   OpenSim    opensim-org/opensim-core tag 4.6 (headers only; the libraries come from the wheel)
#   Simbody    simbody/simbody 80a3f10a (the commit opensim-core 4.6's dependencies/CMakeLists.txt pins)
#   spdlog     gabime/spdlog (headers; OpenSim 4.6 pins v1.15.3, see SPDLOG_REF below)
#   libraries  the PyPI wheel opensim==4.6 (libosim*.so, libSimTK*.so.3.9; GCC 14, C++11 ABI)
# The wheel ships no headers and no OpenSimConfig.cmake, so this writes a small OpenSimConfig.cmake
# whose imported targets (osimTools, ...) point at the wheel's libraries and the headers above;
# SCONE's own CMake files are used unchanged.
#
# Usage: scripts/build-scone-opensim.sh [BUILD_ROOT]     (default /tmp/scone-osim)
#   env: OSIM_VENV=a venv with opensim==4.6 (default: made under BUILD_ROOT), JOBS=2, MIRROR=/work/.mirror
# Result: $BUILD_ROOT/build/bin/sconecmd and $BUILD_ROOT/env.sh (sets LD_LIBRARY_PATH to the wheel).
set -euo pipefail

ROOT=$(realpath -m "${1:-/tmp/scone-osim}")
MIRROR=${MIRROR:-/work/.mirror}
JOBS=${JOBS:-2}
SCONE_REF=6a315db78ef29370c7ed1fb2d8bb81b371544338
XO_REF=40de77423f6db8af201ce5c6358f96e3ee9c830d
SPOT_REF=3bd1d7c1d05da9f487e7eea919a2716b37661e30
OPENSIM_REF=4.6
SIMBODY_REF=80a3f10a6daa26c8aaf18f2c672cf385b227e62c
SPDLOG_REF=${SPDLOG_REF:-v1.15.3}
OSIM_VENV=${OSIM_VENV:-$ROOT/venv}

mkdir -p "$ROOT"
cd "$ROOT"

# A bare git dir for owner/name: the local mirror if present, else a fresh bare clone from GitHub.
repo() {
    local m="$MIRROR/${1/\//+}/repo"
    if [ -d "$m" ]; then echo "$m"; return; fi
    local b="$ROOT/git/${1/\//+}"
    [ -d "$b" ] || git clone -q --bare "https://github.com/$1.git" "$b"
    echo "$b"
}
# Export tree $2 of repo $1 (optionally only paths $4...) into directory $3. Blob by blob, not
# `git archive`: the local mirrors lack some large blobs (test data, Windows DLLs) that no build needs;
# each missing one is named, and the build fails later if it needed one.
export_tree() {
    local name=$1 g; g=$(repo "$1"); local ref=$2 dst=$3; shift 3
    rm -rf "$dst"; mkdir -p "$dst"
    git --git-dir="$g" ls-tree -r "$ref" -- "$@" | while read -r mode type obj path; do
        [ "$type" = blob ] || continue
        mkdir -p "$dst/$(dirname "$path")"
        git --git-dir="$g" cat-file blob "$obj" >"$dst/$path" 2>/dev/null \
            || { echo "note: $name lacks blob $path (skipped)" >&2; rm -f "$dst/$path"; }
    done
}

echo "== sources"
export_tree tgeijten/scone-core "$SCONE_REF" src/scone
export_tree tgeijten/xo "$XO_REF" src/scone/submodules/xo
export_tree tgeijten/spot "$SPOT_REF" src/scone/submodules/spot
export_tree opensim-org/opensim-core "$OPENSIM_REF" src/opensim OpenSim Vendors/lepton/include
export_tree simbody/simbody "$SIMBODY_REF" src/simbody SimTKcommon SimTKmath Simbody
spdlog_git=$(repo gabime/spdlog)
if ! git --git-dir="$spdlog_git" rev-parse -q --verify "$SPDLOG_REF^{commit}" >/dev/null; then
    # The local spdlog mirror predates v1.15 (fmt 11): its bundled fmt has no base.h (fmt 11 split
    # core.h), which OpenSim's Logger.h names; the shim below maps it. Only the inline logging
    # templates in OpenSim's headers use these headers, and the version script below keeps their
    # copies inside libsconeopensim4.so, away from the wheel's spdlog.
    echo "note: spdlog $SPDLOG_REF not in $spdlog_git; using its HEAD with a base.h shim" >&2
    SPDLOG_REF=HEAD
fi
export_tree gabime/spdlog "$SPDLOG_REF" src/spdlog include
base=src/spdlog/include/spdlog/fmt/bundled/base.h
[ -f "$base" ] || printf '#pragma once\n// fmt 11 base.h == fmt 10 core.h (build-scone-opensim.sh)\n#include "core.h"\n' > "$base"

# SCONE 2.4.4 is written against SCONE's own OpenSim 4 build, which still has the wrappers that
# OpenSim 4.0 deprecated and 4.6 removed. The same calls under their 4.6 names (OpenSim 4.0's
# ContactGeometry.h defined getBody() as getFrame(), getLocation()/getOrientation() as
# get_location()/get_orientation()); Manager::halt() is dropped: SCONE steps with its own
# SimTK::TimeStepper, never Manager::integrate, so halting the Manager stopped nothing.
m4=src/scone/src/sconelib/sconeopensim4/ModelOpenSim4.cpp
sed -i -e 's/cg_osim->getBody()/cg_osim->getFrame()/' -e 's/cg_osim->getLocation()/cg_osim->get_location()/' \
    -e 's/cg_osim->getOrientation()/cg_osim->get_orientation()/' \
    -e 's|m_pOsimManager->halt();.*|// Manager::halt(): gone in OpenSim 4.6; stepping is by SimTK::TimeStepper (build-scone-opensim.sh)|' "$m4"
# Several files name OpenSim classes (SmoothSphereHalfSpaceForce, CustomJoint) they never include:
# SCONE's MSVC build gets all of OpenSim as sconeopensim4's precompiled header <OpenSim/OpenSim.h>
# (its CMakeLists.txt), its Linux build does not. Include it first, as the PCH would.
for f in src/scone/src/sconelib/sconeopensim4/*.cpp; do
    grep -q "^#include <OpenSim/OpenSim.h> // build-scone" "$f" \
        || sed -i '1i #include <OpenSim/OpenSim.h> // build-scone-opensim.sh: MSVC builds get it as the precompiled header' "$f"
done

# libsconeopensim4.so exports only scone:: names. Left at GCC's default it also exports its copies
# of every inline OpenSim/spdlog function and the STB_GNU_UNIQUE statics in OpenSim's inline
# getClassName() (`OpenSim::Coordinate::getClassName()::name`); loaded before libosimCommon, those
# copies interpose on the wheel's own: OpenSim's type registration then logs "Object.registerType:
# no type name has been set", the model fails to load (CoordinateLimitForce: Invalid coordinate),
# and with spdlog headers other than the wheel's (v1.15.3) the log call itself segfaults.
cat > src/scone/src/sconelib/sconeopensim4/sconeopensim4.map <<'MAP'
{
  global: extern "C++" { scone::*; "typeinfo for scone::*"; "typeinfo name for scone::*"; "vtable for scone::*"; };
  local: *;
};
MAP
echo 'target_link_options(sconeopensim4 PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/sconeopensim4.map") # build-scone-opensim.sh' \
    >> src/scone/src/sconelib/sconeopensim4/CMakeLists.txt

echo "== OpenSim 4.6 wheel"
if [ ! -d "$OSIM_VENV/lib" ]; then
    python3 -m venv "$OSIM_VENV"
    "$OSIM_VENV/bin/pip" install -q opensim==4.6
fi
CMAKE=$(command -v cmake || true)
if [ -z "$CMAKE" ]; then
    [ -x "$ROOT/tools/bin/cmake" ] || { python3 -m venv "$ROOT/tools"; "$ROOT/tools/bin/pip" install -q cmake; }
    CMAKE=$ROOT/tools/bin/cmake
fi
OSIM_LIB=$("$OSIM_VENV/bin/python" -c 'import os, importlib.util as u; print(os.path.dirname(u.find_spec("opensim").origin))')
OSIM_LIBS_EXTRA=$(realpath "$OSIM_LIB/../opensim.libs")

echo "== OpenSimConfig.cmake"
mkdir -p cmake
{
    echo "# Written by scripts/build-scone-opensim.sh: OpenSim 4.6 from the PyPI wheel + source headers."
    echo "set(OpenSim_VERSION 4.6)"
    incs="$ROOT/src/opensim;$ROOT/src/opensim/Vendors/lepton/include;$ROOT/src/spdlog/include"
    for d in $(find "$ROOT/src/simbody" -type d -name include | sort); do incs="$incs;$d"; done
    dep() { # target, file, dependencies
        echo "add_library($1 SHARED IMPORTED)"
        echo "set_target_properties($1 PROPERTIES IMPORTED_LOCATION \"$OSIM_LIB/$2\""
        echo "  INTERFACE_INCLUDE_DIRECTORIES \"$incs\" INTERFACE_LINK_LIBRARIES \"$3\")"
    }
    echo "if(NOT TARGET osimTools)"
    dep SimTKcommon libSimTKcommon.so.3.9 ""
    dep SimTKmath libSimTKmath.so.3.9 "SimTKcommon"
    dep SimTKsimbody libSimTKsimbody.so.3.9 "SimTKmath;SimTKcommon"
    dep osimLepton libosimLepton.so ""
    dep osimCommon libosimCommon.so "osimLepton;SimTKsimbody;SimTKmath;SimTKcommon"
    dep osimSimulation libosimSimulation.so "osimCommon"
    dep osimActuators libosimActuators.so "osimSimulation;osimCommon"
    dep osimAnalyses libosimAnalyses.so "osimActuators;osimSimulation;osimCommon"
    dep osimTools libosimTools.so "osimAnalyses;osimActuators;osimSimulation;osimCommon"
    echo "endif()"
} > cmake/OpenSimConfig.cmake
cat > cmake/OpenSimConfigVersion.cmake <<'VER'
set(PACKAGE_VERSION 4.6)
if(PACKAGE_FIND_VERSION VERSION_GREATER PACKAGE_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
else()
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
endif()
VER

echo "== configure"
"$CMAKE" -S src/scone -B build -DCMAKE_BUILD_TYPE=Release \
    -DSCONE_OPENSIM_4=ON -DSCONE_LUA=OFF -DSCONE_PYTHON=OFF -DSCONE_HYFYDY=OFF \
    -DXO_TEST_ENABLED=OFF -DOpenSim_DIR="$ROOT/cmake" \
    -DCMAKE_BUILD_RPATH="$OSIM_LIB;$OSIM_LIBS_EXTRA" >build-configure.log

echo "== build (sconecmd and what it needs)"
"$CMAKE" --build build --target sconecmd -j "$JOBS"

cat > env.sh <<ENV
# source me: the OpenSim 4.6 wheel's libraries for sconecmd
export LD_LIBRARY_PATH="$OSIM_LIB:$OSIM_LIBS_EXTRA:$ROOT/build/bin\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
ENV
echo "built $ROOT/build/bin/sconecmd (source $ROOT/env.sh before running it)"
