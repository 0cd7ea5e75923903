from vsplan.cli import main

raise SystemExit(main())
