from cepb_annotate.cli import main

raise SystemExit(main())
