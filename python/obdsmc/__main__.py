import sys

from obdsmc.cli import main

sys.exit(main())
