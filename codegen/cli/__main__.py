"""__main__.py - `python -m codegen.cli`: the `ccgen` command line, as the console script runs it."""
import sys

from codegen.cli import main

sys.exit(main())
