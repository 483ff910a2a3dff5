import sys

from workers.program import main

sys.exit(main())
