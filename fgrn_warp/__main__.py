from fgrn_warp.cli import main

raise SystemExit(main())
