"""`python -m lenticad` and the `lenticad` console script: the same command."""

import sys


def entry() -> None:
    """Run the CLI and exit with its code; Ctrl-C while the CLI itself loads exits 130 too, in one line."""
    try:
        from .cli import main
    except KeyboardInterrupt:  # before the CLI's own handling starts (loading typer and rich)
        sys.stderr.write("lenticad: interrupted\n")
        sys.exit(130)
    sys.exit(main())


if __name__ == "__main__":
    entry()
