"""Every code block of the README and of the docs site is run as written, page by page in a fresh
directory, in the order a reader meets it: ``python`` blocks in one interpreter per page (a block
sees the names of the blocks before it), ``bash`` blocks command by command (``rfnoc`` and ``python``
commands; ``pip install`` is what ``.ci/run`` itself does, and ``--seeds N`` runs with 2 seeds, so
the page's sweeps take seconds), ``yaml`` blocks parsed as a scenario file's YAML. ``text`` blocks are
output and synopses, not code; a block without a language is refused, so none slips past."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT

PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```[ \t]*$", re.S | re.M)  # a closing fence is bare, as Markdown wants
RUNNABLE = ("python", "bash", "yaml")

# Runs in the page's directory: each block as the page gives it.
DRIVER = r"""
import json, shlex, subprocess, sys
blocks = json.load(open(sys.argv[1]))
namespace = {"__name__": "__main__"}
for lang, code in blocks:
    if lang == "python":
        exec(compile(code, "<docs>", "exec"), namespace)
    elif lang == "yaml":
        from rfnoc.scenario import yaml_load
        yaml_load(code)
    else:
        for line in code.replace("\\\n", " ").splitlines():
            argv = shlex.split(line)
            if not argv or argv[0] == "pip":
                continue
            for i in range(1, len(argv)):  # --seeds N: 2 seeds
                if argv[i - 1] == "--seeds":
                    argv[i] = "2"
            if argv[0] == "rfnoc":
                argv = [sys.executable, "-m", "rfnoc", *argv[1:]]
            elif argv[0] == "python":
                argv = [sys.executable, *argv[1:]]
            else:
                raise SystemExit(f"a bash block runs rfnoc, python or pip, not {argv[0]!r}: {line}")
            done = subprocess.run(argv, capture_output=True, text=True)
            if done.returncode != 0:
                raise SystemExit(f"{line}\nexit {done.returncode}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}")
"""


def blocks(page: Path) -> list[tuple[str, str]]:
    return FENCE.findall(page.read_text(encoding="utf-8"))


def test_every_block_says_what_it_is_and_ends_where_markdown_ends_it():
    for page in PAGES:
        for lang, code in blocks(page):
            assert lang in (*RUNNABLE, "text"), f"{page.name}: a block without a language: {code[:60]!r}"
        fences = [line for line in page.read_text(encoding="utf-8").splitlines() if line.startswith("```")]
        closers = fences[1::2]  # a closing fence with a language opens nothing and closes nothing in Markdown
        assert all(c.strip() == "```" for c in closers), f"{page.name}: a closing fence {closers} is not bare"


@pytest.mark.parametrize("page", [p for p in PAGES if any(lang in RUNNABLE for lang, _ in blocks(p))],
                         ids=lambda p: p.name)  # fmt: skip
def test_the_page_runs_as_written(page, tmp_path):
    pytest.importorskip("pandas")
    pytest.importorskip("matplotlib")
    listing = tmp_path / "blocks.json"
    listing.write_text(json.dumps([b for b in blocks(page) if b[0] in RUNNABLE]))
    done = subprocess.run([sys.executable, "-c", DRIVER, str(listing)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=900)  # fmt: skip
    assert done.returncode == 0, f"{page.name}: {done.stdout[-3000:]}{done.stderr[-3000:]}"


def test_the_readme_is_short_and_its_links_lead_somewhere():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(readme.splitlines()) <= 250
    for target in re.findall(r"\]\(([^)#]+)\)", readme):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target
