#!/usr/bin/env bash
# Developer build of the C++ core, tests and the Python extension into build/dev-NAME, without touching
# site-packages. Afterwards: PYTHONPATH=build/dev-NAME/python python -m pytest tests/python
#   tools/devbuild.sh NAME [extra cmake args]
set -euo pipefail
name=${1:?usage: tools/devbuild.sh NAME}; shift
dir=build/dev-$name
launcher=""
command -v ccache >/dev/null && launcher="-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
if [ ! -f "$dir/CMakeCache.txt" ]; then
  cmake -S . -B "$dir" -DCMAKE_BUILD_TYPE=Release -DMACRONAV_BUILD_PYTHON=ON \
    -Dpybind11_DIR="$(python3 -m pybind11 --cmakedir)" -DPython_EXECUTABLE="$(command -v python3)" $launcher "$@"
fi
cmake --build "$dir" -j "${JOBS:-2}"
echo "PYTHONPATH=$dir/python"
