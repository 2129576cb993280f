import sys

from fem_band.app.cli.main import main

sys.exit(main())
