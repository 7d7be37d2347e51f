"""railcart's CLI as on a machine without scipy (tests/test_results.py)."""
import sys


class NoScipy:  # as on a machine without scipy
    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ModuleNotFoundError(f"No module named {name!r}")
sys.meta_path.insert(0, NoScipy())
from railcart.cli import main  # noqa: E402  (after the finder is in place)

sys.exit(main(sys.argv[1:]))
