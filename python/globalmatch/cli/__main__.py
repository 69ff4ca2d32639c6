"""``python -m globalmatch.cli``: the same command line as ``globalmatch``."""

import sys

from globalmatch.cli import main

if __name__ == "__main__":
    sys.exit(main())
