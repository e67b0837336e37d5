import sys

from sprayer.cli import main

sys.exit(main())
