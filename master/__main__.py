"""``python -m master``: the command line (:mod:`master.cli`).

The process exits normally: the FMUs' export library (``fmus/export/pyfmi2.c``)
leaves nothing to tear down at exit (pythonfmu 0.7.0's own binary did, and made
this module leave through ``os._exit``).  Importing the module runs nothing (the API
reference imports every module of the package)."""
import sys

from master.cli import main

if __name__ == "__main__":
    sys.exit(main())
