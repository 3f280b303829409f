import sys

from ag2jax.cli import main

sys.exit(main())
