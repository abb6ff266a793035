"""Settings for the whole suite.

The suite compiles its kernels with Taichi's fast compile (``ICETANK_KERNEL_OPT=fast``, see
:data:`taichi_ice.runtime.KERNEL_OPTS`) unless the environment already names a mode: on the
2-core CI machine the solver's step kernels compile in seconds instead of 5 to 7 minutes
each, which is what keeps a run from an empty kernel cache within CI's budget. Both modes
give the same results bit for bit
(``test_fast_and_full_kernels_give_the_same_results``); ``ICETANK_KERNEL_OPT=full python -m
pytest`` runs the suite on the library's default kernels. Set here, at import, so that the
CLI and solver subprocesses the tests start inherit it.
"""

import os

os.environ.setdefault("ICETANK_KERNEL_OPT", "fast")
