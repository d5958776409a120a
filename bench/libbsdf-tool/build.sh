#!/bin/sh
# Builds libbsdf-tool against an already built libbsdf (see README.md).
#
#   build.sh LIBBSDF_SRC [LIBBSDF_BUILD] [OUT]
#
#   LIBBSDF_SRC    libbsdf source tree (has include/libbsdf/), e.g. /work/peers/libbsdf
#   LIBBSDF_BUILD  its CMake build directory holding liblibbsdf.a (default: LIBBSDF_SRC/build)
#   OUT            binary to write (default: LIBBSDF_BUILD/libbsdf-tool, outside the gonio tree)
#
# Runs at low priority on one core; needs g++ (C++17) and Eigen 3 (Debian: libeigen3-dev).
set -eu

if [ $# -lt 1 ]; then
    sed -n '2,10p' "$0"
    exit 2
fi
SRC=$(cd "$1" && pwd)
BUILD=${2:-$SRC/build}
BUILD=$(cd "$BUILD" && pwd)
OUT=${3:-$BUILD/libbsdf-tool}
HERE=$(cd "$(dirname "$0")" && pwd)
EIGEN=${EIGEN3_INCLUDE_DIR:-/usr/include/eigen3}

[ -f "$SRC/include/libbsdf/Brdf/Brdf.h" ] || { echo "no libbsdf headers under $SRC/include" >&2; exit 1; }
[ -f "$BUILD/liblibbsdf.a" ] || { echo "no $BUILD/liblibbsdf.a: build libbsdf first" >&2; exit 1; }
[ -f "$EIGEN/Eigen/Core" ] || { echo "no Eigen at $EIGEN (set EIGEN3_INCLUDE_DIR)" >&2; exit 1; }

# -msse3 matches the flags libbsdf's CMakeLists uses, so Eigen types have the same layout.
# If libbsdf was built with OpenMP (LIBBSDF_USE_OPENMP=ON, its default), add -fopenmp.
OMP=""
if grep -q 'OpenMP_CXX_FLAGS:STRING=-fopenmp' "$BUILD/CMakeCache.txt" 2>/dev/null &&
   grep -q 'LIBBSDF_USE_OPENMP:BOOL=ON' "$BUILD/CMakeCache.txt" 2>/dev/null; then
    OMP="-fopenmp"
fi

set -x
nice -n 19 g++ -std=c++17 -O2 -msse3 $OMP -Wall -Wextra \
    -I"$SRC/include" -I"$EIGEN" \
    "$HERE/main.cpp" "$BUILD/liblibbsdf.a" $OMP -o "$OUT"
