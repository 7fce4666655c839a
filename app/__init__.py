"""The command line and the live loop: the only place that wires devices, assist and feedback."""

import os

# numpy's OpenBLAS keeps a pool of threads that busy-wait between calls; in the live loop they
# spin against onnxruntime and the planner for the same cores (on a 2-core machine the loop's
# throughput against the model's rose by a third without them; `OPENBLAS_NUM_THREADS=2 assist
# bench --suite live` shows the difference). The planner's matrices are small, so one BLAS
# thread costs nothing. Set OPENBLAS_NUM_THREADS yourself to override.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
