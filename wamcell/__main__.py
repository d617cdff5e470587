from wamcell.cli import main

raise SystemExit(main())
