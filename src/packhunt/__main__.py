import sys

from packhunt.cli import main

sys.exit(main())
