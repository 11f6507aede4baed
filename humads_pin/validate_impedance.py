"""``python -m humads_pin.validate_impedance``: the arm impedance validation (paper section III);
the command lives in cli.validate_impedance."""

from humads_pin.cli.common import run
from humads_pin.cli.validate_impedance import main

if __name__ == "__main__":
    run(main, fast_exit=True)
