"""Command line of meshlevel (installed as the import package ``meshlevel_cli``)."""

import os

# One BLAS thread: meshlevel's hot loops are sparse products and small batched
# algebra, not BLAS; OpenBLAS's thread pool start-up costs ~35 ms per run.
# A user's own setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# No transparent huge pages for numpy's large arrays: on a loaded machine the kernel compacts memory
# to find them, and fresh arrays then cost up to 3 ms per MB (400 MB of np.ones: 0.5-1.3 s against
# 0.13 s without). Measured on the chained fsaverage5 heat (2.3 M band voxels): 8.5-9.6 s -> 7.8-8.0 s.
# A user's own setting wins.
os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
