#!/usr/bin/env bash
# The PyTorch reference of `foresight bench model` (not needed by the graph or the
# tests): a separate venv, .venv-bench, with torch from PyPI. PyPI's Linux wheel
# pulls its CUDA libraries too (about 3 GB); the benchmark runs it on the CPU.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! .venv-bench/bin/python -c "import torch, numpy" 2>/dev/null; then
    python3 -m venv .venv-bench
    .venv-bench/bin/pip install -q --upgrade pip
    .venv-bench/bin/pip install -q torch==2.15.0 numpy
fi
.venv-bench/bin/python -c "import torch; print('setup-bench: torch', torch.__version__)"
