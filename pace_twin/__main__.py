from pace_twin.cli import main

raise SystemExit(main())
