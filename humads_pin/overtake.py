"""``python -m humads_pin.overtake``: the overtaking study (the command lives in cli.overtake)."""

from humads_pin.cli.common import run
from humads_pin.cli.overtake import main

if __name__ == "__main__":
    run(main, fast_exit=True)
