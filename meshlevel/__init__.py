"""meshlevel: PDE regularization of data on triangle meshes and level sets.

The package is imported lazily: ``import meshlevel`` costs nothing beyond
numpy, so that the command line starts fast.
"""

__version__ = "0.1.0"

from .errors import DataError, MeshlevelError, UsageError  # noqa: F401
from .surface import Surface  # noqa: F401
