import sys

from uavsim.app.cli import main

sys.exit(main())
