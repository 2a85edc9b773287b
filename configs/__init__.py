"""The shipped YAML files, installed as the package ``tt_envs.configs`` (see pyproject.toml).

This file only makes the folder a regular package, so that ``importlib.resources`` finds it in a
wheel, in a plain ``pip install .`` and in an editable install alike (an editable install cannot
map a folder without ``__init__.py`` to another package name). Read the files through
:mod:`tt_envs.resources`, never relative to the source tree.
"""
