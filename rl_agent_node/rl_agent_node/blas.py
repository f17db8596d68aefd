"""One BLAS thread for the small matrices of the deep learners.

OpenBLAS splits a product over its threads even at the sizes of these networks (a 256 x 64
batch through a 64 x 64 layer), and on a machine whose cores are all busy its threads wait
for each other far longer than the product takes. numpy loads OpenBLAS before any code of
ours runs, so ``OPENBLAS_NUM_THREADS`` set then no longer counts; this sets the thread count
of the library already loaded, through its own entry point (what threadpoolctl does).
"""
from __future__ import annotations

import ctypes


_SETTERS = ('scipy_openblas_set_num_threads64_', 'scipy_openblas_set_num_threads',
            'openblas_set_num_threads64_', 'openblas_set_num_threads')


def limit_blas_threads(threads: int = 1) -> bool:
    """Sets every loaded OpenBLAS to ``threads`` threads; False when none was found (another
    BLAS, or not Linux)."""
    try:
        with open('/proc/self/maps') as maps:
            paths = {line.split()[-1] for line in maps
                     if 'openblas' in line.rsplit('/', 1)[-1].lower()}
    except OSError:
        return False
    done = False
    for path in sorted(paths):
        try:
            library = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _SETTERS:
            setter = getattr(library, name, None)
            if setter is not None:
                setter(int(threads))
                done = True
                break
    return done
