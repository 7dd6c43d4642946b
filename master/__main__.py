"""``python -m master``: the command line (:mod:`master.cli`).

The process exits normally: the FMUs' export library (``fmus/export/pyfmi2.c``)
leaves nothing to tear down at exit (pythonfmu 0.7.0's own binary did, and made
this module leave through ``os._exit``)."""
import sys

from master.cli import main

sys.exit(main())
