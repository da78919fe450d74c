"""report.html in a real browser: headless Chromium (Debian's `chromium`, installed by
`make sysdeps`) at 1280 px: the page does not scroll sideways, the metrics table and its
status column lie inside the 1280 px, and the screenshot shows the status cells."""
import json
import re
import shutil
import subprocess

import pytest

from tvh_helpers import imu_experiment, kinematic_model, pose_experiment  # noqa: F401 (fixture)
from tvharness.validate import validate

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
pytestmark = pytest.mark.skipif(
    CHROMIUM is None, reason="SKIPPED: no chromium on PATH, report.html not rendered "
                             "(make sysdeps installs Debian's chromium as root)")
WIDTH = 1280
MEASURE = """<script>
const box = el => { const b = el.getBoundingClientRect(); return [b.left, b.right]; };
const m = {innerWidth: window.innerWidth, scrollWidth: document.documentElement.scrollWidth,
  table: box(document.getElementById('metrics')),
  status: [...document.querySelectorAll('td.status')].map(box),
  last: [...document.querySelectorAll('#metrics tr')].map(r => box(r.lastElementChild))};
const pre = document.createElement('pre'); pre.id = 'measure'; pre.textContent = JSON.stringify(m);
document.body.appendChild(pre);
</script>"""


def chromium(*args):
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                           f"--window-size={WIDTH},900", *args], capture_output=True, text=True, timeout=120)


@pytest.fixture
def wide_report(tmp_path, pose_experiment):
    """A report with every column: every metric (an IMU experiment), the paper's value (a pose
    experiment with a paper_reference), long names and many thresholds."""
    pose_experiment(meta_changes={"name": "a_rather_long_experiment_name_without_any_spaces_in_it",
                                  "paper_reference": {"rmse_Y": 0.0118, "source": "the paper's Table 3"},
                                  "acceptance": {"gate": True, "thresholds": {
                                      k: 1.0 for k in ("rmse_Y", "rmse_X", "rmse_pos", "rmse_psi", "final_error",
                                                       "max_lateral", "cross_track_rms", "cross_track_max")}}})
    imu_experiment(tmp_path / "exp")
    out = tmp_path / "report"
    validate([tmp_path / "exp"], out=out, model=kinematic_model)
    return out


def test_report_fits_1280_px_and_shows_the_status_column(wide_report, tmp_path):
    page = (wide_report / "report.html").read_text()
    table = page.split("<table id='metrics'>")[1].split("</table>")[0]
    assert table.split("</tr>")[0].count("<th>") == 18  # the wide case: all 11 metric columns, paper, thresholds
    probe = wide_report / "measure.html"
    probe.write_text(page.replace("</body>", MEASURE + "</body>"))
    r = chromium("--dump-dom", probe.as_uri())
    found = re.search(r'<pre id="measure">(.*?)</pre>', r.stdout)
    assert found, r.stderr[-2000:]
    m = json.loads(found.group(1))
    assert m["innerWidth"] == WIDTH, m
    assert m["scrollWidth"] <= WIDTH, f"the page scrolls sideways: {m['scrollWidth']} px > {WIDTH} px"
    assert m["table"][1] <= WIDTH and len(m["status"]) == 2
    assert all(0 <= left and right <= WIDTH for left, right in m["status"] + m["last"]), m
    # the screenshot: the status cells' colour ("pass" green, "FAIL" red) is on it
    shot = tmp_path / "shot.png"
    chromium(f"--screenshot={shot}", (wide_report / "report.html").as_uri())
    from PIL import Image
    im = Image.open(shot).convert("RGB")
    assert im.size == (WIDTH, 900)
    colours = {c for _, c in im.getcolors(WIDTH * 900)}
    assert {(200, 240, 200), (248, 192, 192)} & colours, "no status cell in the screenshot"
