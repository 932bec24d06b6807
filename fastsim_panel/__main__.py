import sys

from fastsim_panel.cli import main

sys.exit(main())
