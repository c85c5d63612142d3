#!/usr/bin/env bash
# Installs every Debian 12 package ratebench builds, tests and benchmarks with.
# Idempotent: packages already present are skipped, so a second run is quick.
# Packages are installed without their "Recommends", so every package a test
# runs or imports is named here, even when another one usually pulls it in.
# One package a line, so that additions merge cleanly.
set -euo pipefail

packages=(
  # the build
  build-essential
  cmake
  ninja-build
  pkg-config
  git                  # the version stamp (cmake/GitVersion.cmake)
  ccache               # optional compiler launcher (scripts/stress-test.sh uses it when present)
  # libraries
  libeigen3-dev
  libceres-dev
  libmodbus-dev
  libserialport-dev
  libsqlite3-dev
  libyaml-cpp-dev
  nlohmann-json3-dev
  libcli11-dev
  libfast-float-dev
  libboost-math-dev
  libssl-dev           # SHA-256 of procedures (libcrypto)
  libpq-dev            # the lab store's PostgreSQL backend (libpq)
  # tests and benchmarks
  libgtest-dev
  libgmock-dev
  libbenchmark-dev
  libasan8             # the asan preset's runtimes (g++ pulls them in; named because the tests need them)
  libubsan1
  libtsan2             # the tsan preset
  sqlite3              # the sqlite3 shell, to read a trial store by hand
  postgresql           # the lab-store tests start a server of their own (initdb, pg_ctl, psql, pg_isready: tests/tools/pg_server.sh)
  clang                # the libFuzzer targets (cmake --preset fuzz)
  libclang-rt-14-dev   # libFuzzer and clang's sanitizer runtimes
  clang-format         # the format_check test (clang-format-14)
  mbpoll               # modbus_peers: an independent Modbus master
  python3
  python3-pymodbus     # modbus_peers: an independent Modbus server
  python3-serial-asyncio  # pymodbus.server imports it (a Recommends of python3-pymodbus)
  python3-serial       # serial_asyncio imports it
  chromium             # report_renders_in_chromium (headless)
  libjs-dygraphs       # the HTML reports' charts (compiled into ratebench)
)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if [ "${#missing[@]}" -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
sudo_cmd=()
[ "$(id -u)" -eq 0 ] || sudo_cmd=(sudo)
export DEBIAN_FRONTEND=noninteractive
"${sudo_cmd[@]}" apt-get update -qq
"${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
