"""Allow ``python -m lcfusion.app.cli``."""

from lcfusion.app.cli import main

raise SystemExit(main())
