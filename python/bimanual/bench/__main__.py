"""``python -m bimanual.bench ...``: the same as ``bimanual bench ...`` (parsed in bimanual.cli)."""

import sys

from bimanual import cli

if __name__ == "__main__":
    sys.exit(cli.main(["bench", *sys.argv[1:]]))
