import sys

from avoidd.cli import main

sys.exit(main())
