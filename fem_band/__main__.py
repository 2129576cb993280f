import sys

try:  # an interrupt while the command line is still being imported is a clean stop too
    from fem_band.app.cli.main import main
except KeyboardInterrupt:
    sys.stderr.write("fem-band: interrupted\n")
    sys.exit(130)
sys.exit(main())
