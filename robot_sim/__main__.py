import sys

from robot_sim.program import main

sys.exit(main())
