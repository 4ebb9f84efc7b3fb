"""``python -m opportune``: the ``opportune`` command.

This folder is installed as the ``opportune`` package itself (a package-dir
mapping in pyproject.toml), holding this file and ``layer.py`` (``opportune.layer``, the layer API's supported surface): ``components/``,
``schemas/`` and ``deploy/`` are installed beside it as
``opportune.components``, ``opportune.schemas`` and ``opportune.deploy``.
"""

import sys

from opportune.components.cli import main

sys.exit(main())
