#!/usr/bin/env bash
# Installs every Debian 12 package that building, running and testing pbac need.
# Idempotent: packages already present are skipped, and nothing runs apt when all are there.
# Uses sudo when not root. Nothing is ever downloaded at CMake configure time.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libmujoco-dev libqhull-dev      # physics; MuJoCo's CMake config needs qhull's headers
  libtbb-dev
  libdnnl-dev                  # oneDNN: the kernels' GEMM, JIT-compiled for the CPU's ISA
  ocl-icd-opencl-dev           # Debian's dnnl-config.cmake finds OpenCL (its GPU runtime); only
                               # recommended by libdnnl-dev, which --no-install-recommends skips
  libbenchmark-dev libgtest-dev
  libcli11-dev nlohmann-json3-dev libtomlplusplus-dev
  libspdlog-dev libfmt-dev
  librandom123-dev zlib1g-dev  # zlib: CRC-32 of checkpoint sections
  libssl-dev                   # OpenSSL libcrypto: SHA-256 of a user's model file (env.model_file)
  clang libclang-rt-14-dev     # the libFuzzer smoke test (tests/fuzz)
  python3-matplotlib python3-numpy  # figures (pbac::plot runs matplotlib): pbac-bench's sweep.png;
                                    # numpy: tools/pbac_actor.py (the exported actor) and its test
  libboost-dev                 # pbac report: Boost.Math's Student t distribution (t-tests)
  python3-scipy                # tests: the report's statistics against scipy.stats
  pybind11-dev python3-dev     # the Python package (python/): pybind11 module over the engine
  libavcodec-dev libavformat-dev libavutil-dev libswscale-dev  # pbac render: MP4 and PNG (FFmpeg)
  libosmesa6-dev libegl-dev libegl-mesa0 libgl1-mesa-dri  # pbac render: headless GL (EGL, OSMesa)
  ffmpeg                       # tests: ffprobe reads the rendered MP4 back
  python3-pytest               # tests: the Python package (tests/python)
  python3-setuptools python3-wheel python3-venv python3-pip  # pip install --no-build-isolation .
  slurm-wlm munge              # tests: pbac sweep --executor slurm on a real one-node Slurm
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed' || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install_deps: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install_deps: not root and no sudo; install: ${missing[*]}" >&2; exit 1; }
  SUDO=sudo
else
  SUDO=
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
