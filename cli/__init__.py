"""Command line of meshlevel (installed as the import package ``meshlevel_cli``)."""

import os

# One BLAS thread: meshlevel's hot loops are sparse products and small batched algebra, not BLAS,
# and a thread pool's start-up is paid by every short run. A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# No transparent huge pages for numpy's large arrays: when memory is fragmented the kernel compacts
# it to find them and fresh arrays stall (benchmarks/README.md). A user's own setting wins.
os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
