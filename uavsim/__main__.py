import sys

from uavsim.cli import main

sys.exit(main())
