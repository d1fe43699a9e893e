"""The ``rfnoc`` command's entry point: as little as possible is imported before Ctrl-C is handled."""

import sys


def main() -> None:
    try:
        from rfnoc.cli import main as cli_main
    except KeyboardInterrupt:  # Ctrl-C while the CLI's modules load: no traceback
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    cli_main()


if __name__ == "__main__":
    main()
