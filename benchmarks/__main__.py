import sys

if len(sys.argv) > 1 and sys.argv[1] == "gradients":
    from .gradients import main as gradients_main

    sys.exit(gradients_main(sys.argv[2:]))
if len(sys.argv) > 1 and sys.argv[1] == "tables":
    from .readme_tables import main as tables_main

    sys.exit(tables_main(sys.argv[2:]))
if len(sys.argv) > 1 and sys.argv[1] == "startup":
    from .startup import main as startup_main

    sys.exit(startup_main(sys.argv[2:]))
if len(sys.argv) > 1 and sys.argv[1] == "solvers":
    from .solvers import main as solvers_main

    sys.exit(solvers_main(sys.argv[2:]))

from .core import main

sys.exit(main())
