import sys

from .cli.program import entry

sys.exit(entry())
