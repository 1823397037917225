"""Export PyTorch models to safed model bundles (model.json format safed-model/3).

The package is pure Python (standard library and numpy; torch only for the modules you pass
in). It writes what the safed C++ loader (``safed model inspect DIR``) reads:

- :mod:`safed.safetensors`: safetensors files of float64 tensors with a metadata dict.
- :mod:`safed.export`: :func:`export_bundle`, a bundle with network ``f``, constant ``g``,
  a constant or network disturbance bound ``w``, a constant dual metric ``W`` and the
  min-norm controller.

Every refused input raises :class:`Error` (a ``ValueError``) naming the offending value.
"""

__version__ = "0.1.0"


class Error(ValueError):
    """Input that cannot be exported (or a file that cannot be read); the message names it."""


from . import safetensors  # noqa: E402  (Error must exist before the submodules import it)
from . import export  # noqa: E402
from .export import (  # noqa: E402
    ACTIVATIONS,
    MODEL_FORMAT,
    MLP_FORMAT,
    SYSTEM_FORMAT,
    export_bundle,
    mlp_forward,
    read_mlp,
    validate_system,
)

__all__ = [
    "ACTIVATIONS",
    "Error",
    "MLP_FORMAT",
    "MODEL_FORMAT",
    "SYSTEM_FORMAT",
    "export",
    "export_bundle",
    "mlp_forward",
    "read_mlp",
    "safetensors",
    "validate_system",
    "__version__",
]
