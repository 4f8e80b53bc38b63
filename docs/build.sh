#!/usr/bin/env bash
# Build the krasovskii docs site into docs/_site: strict (any warning fails), offline,
# every code block and figure computed from the checked-out tree (about 25 s of CPU).
#   python -m pip install ".[docs]" && bash docs/build.sh
# Options are passed to mkdocs, e.g.  bash docs/build.sh --site-dir /tmp/site
set -euo pipefail
cd "$(dirname "$0")/.."
export PYTHONPATH="$PWD/src${PYTHONPATH:+:$PYTHONPATH}"
export MPLBACKEND=Agg NO_MKDOCS_2_WARNING=1
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}" OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
exec python -m mkdocs build --strict --clean -f docs/mkdocs.yml "$@"
