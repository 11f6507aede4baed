"""``python -m humads_pin.sweep SPEC.toml``: the sweep command (cli.sweep)."""

from humads_pin.cli.common import run
from humads_pin.cli.sweep import main

run(main, fast_exit=True)
