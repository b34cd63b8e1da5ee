import sys

from cdplan.cli import main

sys.exit(main())
