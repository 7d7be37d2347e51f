"""The benchmarks of issues 5 and 9 (also ``railcart bench``): see railcart.bench for what is measured.

Usage: python benchmarks/bench.py [--quick] [--fmu-dir DIR] [--json FILE]
Results of full runs: benchmarks/RESULTS.md.
"""

import sys

from railcart.bench import main

if __name__ == "__main__":
    sys.exit(main())
