"""The ``rfnoc`` command's entry point: as little as possible is imported before Ctrl-C is handled."""

import sys


def main() -> None:
    if sys.argv[1:] == ["--version"]:  # said without loading the command line (typer, rich): a tenth of a second
        from rfnoc.provenance import made_by, provenance

        print(made_by(provenance([])))
        return
    try:
        from rfnoc.cli import main as cli_main
    except KeyboardInterrupt:  # Ctrl-C while the CLI's modules load: no traceback
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    cli_main()


if __name__ == "__main__":
    main()
