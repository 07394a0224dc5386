"""``python -m synthcap ...`` (and ``torchrun ... -m synthcap train STAGE.toml``): the
``synthcap`` command of :mod:`synthcap.cli`."""

import sys

from synthcap.cli import main

sys.exit(main())
