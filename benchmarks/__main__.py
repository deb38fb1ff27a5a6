import sys

if len(sys.argv) > 1 and sys.argv[1] == "gradients":
    from .gradients import main as gradients_main

    sys.exit(gradients_main(sys.argv[2:]))

from .core import main

sys.exit(main())
