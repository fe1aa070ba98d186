import sys

from morphoarms_ros.cli import main

sys.exit(main())
