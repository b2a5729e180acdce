"""Allow ``python -m lcfusion``."""

from lcfusion.app.cli import main

raise SystemExit(main())
