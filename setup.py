"""Build in a temporary folder, not in the checkout (``pip install .`` leaves no build/).

Everything else is in pyproject.toml. setuptools' ``build`` and ``egg_info`` default to
``./build`` and ``./carsim.egg-info``; a fresh folder per build also keeps a module deleted
from the tree from lingering in ``build/lib`` and shipping in the next wheel.
"""

import atexit
import shutil
import tempfile

from setuptools import setup

_BUILD = tempfile.mkdtemp(prefix="carsim-build-")
atexit.register(shutil.rmtree, _BUILD, ignore_errors=True)

setup(options={"build": {"build_base": _BUILD}, "egg_info": {"egg_base": _BUILD}})
