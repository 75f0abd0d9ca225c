"""The ``formica`` command the wheel installs: the command line of the
Rust core, the same as the binary ``cargo install`` builds."""

import signal
import sys

from . import _formica


def main() -> None:
    # Piped into `head`, end quietly as the binary does.
    if hasattr(signal, "SIGPIPE"):
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    sys.exit(_formica.cli(["formica", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
