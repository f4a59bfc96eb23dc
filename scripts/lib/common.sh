# Shared by scripts/demo and scripts/test: dependency installation and the build.
# Sourced, not executed.

# Every Debian 12 package colonray needs to build, test and run.
COLONRAY_PACKAGES=(
  build-essential cmake ninja-build ccache pkg-config
  libembree-dev libopenmesh-dev libcgal-dev libeigen3-dev libglm-dev libtbb-dev
  libopenimageio-dev openimageio-tools fonts-dejavu-core
  libinsighttoolkit5-dev libgdcm-tools
  libtomlplusplus-dev libcli11-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  python3 python3-vtk9 python3-numpy python3-pydicom python3-skimage ffmpeg
  # real-world input: third-party DICOM and NIfTI test files; clang with libFuzzer (scripts/fuzz)
  python3-nibabel clang-14 libclang-rt-14-dev
  # the Python module (src/python, docs/python.md): binding, its tests, the example's plots
  pybind11-dev python3-dev python3-pytest python3-matplotlib python3-openimageio
  # the viewer (src/viewer, docs/viewer.md): its HTTP server library; the browser test's chromium and DevTools client
  libcpp-httplib-dev chromium python3-websocket
  # studies: a real single-node Slurm cluster for the study tests (docs/studies.md)
  slurm-wlm munge
)

# Installs the packages that are missing; silent when nothing is missing.
colonray_install_deps() {
  local missing=() p
  for p in "${COLONRAY_PACKAGES[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
      missing+=("$p")
    fi
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  local sudo=()
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "error: need root or sudo to install: ${missing[*]}" >&2; return 1; }
    sudo=(sudo)
  fi
  echo "installing ${#missing[@]} missing packages: ${missing[*]}" >&2
  "${sudo[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends \
    "${missing[@]}" >/dev/null
}

# colonray_build <build dir> [cmake options...] : configure (once) and build.
colonray_build() {
  local dir="$1"; shift
  cmake -S . -B "$dir" -G Ninja -Wno-dev "$@" >"$dir.configure.log" 2>&1 || {
    cat "$dir.configure.log" >&2; echo "error: cmake configure failed (log: $dir.configure.log)" >&2; return 1; }
  cmake --build "$dir" -j "$(nproc)"
}
