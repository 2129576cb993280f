"""``python -m fem_band``: the front door, :func:`fem_band.launcher.run`."""

import sys

try:  # Python's own handler until the launcher's is in place (standard library only)
    from fem_band.launcher import run
except KeyboardInterrupt:
    sys.stderr.write("fem-band: interrupted\n")
    sys.exit(130)
sys.exit(run())
