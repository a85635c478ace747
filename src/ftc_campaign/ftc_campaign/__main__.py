import sys

from ftc_campaign.cli import main

sys.exit(main())
