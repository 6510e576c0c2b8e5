"""``python -m platoonlab``: the ``platoonlab`` command line."""

from platoonlab.cli import run

run()
