import sys

from airspeed_fdi.cli import main

sys.exit(main())
