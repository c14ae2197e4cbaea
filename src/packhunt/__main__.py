import sys

from packhunt.frontends.cli import main

sys.exit(main())
