#!/usr/bin/env bash
# The Python benchmark as `cargo xtask bench --peers` runs it: builds the ikseed wheel (maturin,
# release), installs it into the peers' venv ($PEERS_ROOT/venv, default /tmp/peers/venv, made by
# ../shared/bench/peers/setup.sh) and runs bench_python.py there, beside Pinocchio, pytracik and
# the Robotics Toolbox in the same run.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../../.." && pwd)"
venv="${PEERS_ROOT:-/tmp/peers}/venv"
wheels="$repo/target/ikseed-py-wheels"
"$venv/bin/pip" install --quiet "maturin>=1.9.4,<2"
rm -rf "$wheels"
"$venv/bin/maturin" build --release --quiet -m "$repo/crates/ikseed-py/Cargo.toml" -i "$venv/bin/python" --out "$wheels" >&2
"$venv/bin/pip" install --quiet --force-reinstall --no-deps "$wheels"/ikseed-*.whl
exec "$venv/bin/python" "$here/bench_python.py" "$@"
