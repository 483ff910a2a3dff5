"""``python -m portal_service.cli ...``: how ``portal up`` and the tests start each part."""

import sys

from portal_service.cli import main

sys.exit(main())
