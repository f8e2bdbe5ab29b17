"""Print the highest SIMD level numpy dispatches to on this CPU (for NPY_DISABLE_CPU_FEATURES).

``make test-kernels`` sets ``NPY_DISABLE_CPU_FEATURES`` to it, so numpy's loops run one
level lower than this machine would pick. Prints nothing where numpy found no dispatch
target above its baseline.
"""

from __future__ import annotations

from numpy._core import _multiarray_umath as umath

found = [f for f in umath.__cpu_dispatch__ if umath.__cpu_features__.get(f)]
print(found[-1] if found else "")
