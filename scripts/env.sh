# Sourced by the Makefile and scripts: where the shared libtorch lives and how cargo finds it.
# The cache sits outside the clone so every clone on this machine reuses one 4.7 GB install.
ORTHOTACT_CACHE="${ORTHOTACT_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/orthotact}"
TORCH_VERSION=2.13.0
TORCH_VENV="$ORTHOTACT_CACHE/torch-$TORCH_VERSION"
export ORTHOTACT_CACHE TORCH_VENV
# torch-sys asks `python` (inside VIRTUAL_ENV) where the wheel put libtorch.
export VIRTUAL_ENV="$TORCH_VENV"
export PATH="$TORCH_VENV/bin:$PATH"
export LIBTORCH_USE_PYTORCH=1
