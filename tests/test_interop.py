"""An rfnoc log opened by another MCAP implementation: the TypeScript reader, with CRCs checked."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from rfnoc.experiment import run

INTEROP = Path(__file__).parent / "interop"


@pytest.mark.skipif(
    shutil.which("node") is None or not (INTEROP / "node_modules" / "@mcap" / "core").exists(),
    reason="needs node and `npm install --prefix tests/interop` (done by .ci/run)",
)
def test_typescript_reader_opens_the_log(paper_prepared, tmp_path):
    result = run(paper_prepared, 1, tmp_path, ("paper.yaml", b"name: paper\n"))
    out = subprocess.run(
        ["node", str(INTEROP / "read_mcap.mjs"), str(result.path)], check=True, capture_output=True, text=True
    )
    seen = json.loads(out.stdout)
    every_sample = {t: 601 for t in ("/desired", "/nominal", "/truth", "/estimate", "/prior", "/sensors")}
    viz = {t: 601 for t in ("/tf", "/pose/truth", "/pose/estimate", "/pose/nominal", "/scene", "/metrics")}
    assert seen["counts"] == {**every_sample, "/control": 600, "/gain": 600, **viz, "/events": 1}
    records = ["rfnoc.model", "rfnoc.provenance", "rfnoc.scenario", "rfnoc.summary"]  # the reader sorts them
    assert seen["ordered"] and seen["metadata"] == records
    assert seen["attachments"] == ["paper.yaml"]
