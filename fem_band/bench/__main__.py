"""``python -m fem_band.bench [ARGS]``: the benchmark on its own, the same as ``fem-band bench [ARGS]``."""

import sys

from fem_band.launcher import run

sys.exit(run(["bench", *sys.argv[1:]]))
