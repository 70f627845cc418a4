"""Command line of meshlevel (installed as the import package ``meshlevel_cli``)."""

import os

# One BLAS thread: meshlevel's hot loops are sparse products and small batched
# algebra, not BLAS; OpenBLAS's thread pool start-up costs ~35 ms per run.
# A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
