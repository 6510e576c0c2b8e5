"""``python -m platoonlab.cli``."""

from platoonlab.cli import run

run()
