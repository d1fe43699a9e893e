"""The ``rfnoc`` command's entry point: as little as possible is imported before Ctrl-C is handled."""

import sys


def main() -> None:
    if sys.argv[1:] == ["--version"]:  # said without loading the command line (typer, rich): a tenth of a second
        from rfnoc.provenance import made_by, provenance

        print(made_by(provenance([])))
        return
    try:
        if _sweeps_on_local_workers(sys.argv[1:]):
            from rfnoc.executors import start_local_workers

            start_local_workers()  # their start-up (numpy, numba, the kernel: 1-2 s) overlaps the CLI's own
        from rfnoc.cli import main as cli_main
    except KeyboardInterrupt:  # Ctrl-C while the CLI's modules load: no traceback
        sys.stderr.write("interrupted\n")
        sys.exit(130)
    cli_main()


def _sweeps_on_local_workers(args: list[str]) -> bool:
    """Whether the command is a sweep on local worker processes (its default executor), read off the
    arguments before the command line is loaded (a wrong guess only starts an idle forkserver)."""

    def option(name: str) -> str | None:
        for i, a in enumerate(args):
            if a == name:
                return args[i + 1] if i + 1 < len(args) else None
            if a.startswith(name + "="):
                return a.partition("=")[2]
        return None

    local = option("--executor") in (None, "local") and option("--workers") != "1"
    return args[:1] == ["sweep"] and "--help" not in args and local


if __name__ == "__main__":
    main()
