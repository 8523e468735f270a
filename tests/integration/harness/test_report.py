"""``arcus harness report``: the page opens in headless Chromium with every figure loaded and a row per test."""

from __future__ import annotations

import json
import os
import signal
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import pytest
from report_rows import BROKEN, CAMPAIGN, write_campaign

from arcus.runtime.cli.main import main
from arcus.runtime.evaluation.verdicts import judge

pytestmark = pytest.mark.integration

CHROMIUM = Path("/usr/bin/chromium")
#: Appended to a copy of the page: once it has loaded, note how many images decoded, for --dump-dom to show.
PROBE = """<script>
window.addEventListener("load", () => {
  const images = Array.from(document.images);
  const ok = images.filter((img) => img.complete && img.naturalWidth > 0);
  document.body.setAttribute("data-images", String(images.length));
  document.body.setAttribute("data-images-loaded", String(ok.length));
});
</script>"""


def chromium_dom(page: Path, profile: Path) -> str:
    """The DOM of ``page`` after load, as headless Chromium has it (its own process group, killed on a timeout)."""
    if not CHROMIUM.exists():
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")
    args = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        "--virtual-time-budget=5000",
        "--dump-dom",
        page.as_uri(),
    ]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the group this test started, by its id
        proc.communicate()
        raise
    assert proc.returncode == 0
    return out.decode("utf-8")


class PageParser(HTMLParser):
    """Collects the body's probe attributes, the images, and the rows and links of the table of tests."""

    def __init__(self) -> None:
        super().__init__()
        self.body: dict[str, str | None] = {}
        self.images: list[str] = []
        self.rows: list[str] = []
        self.links: list[str] = []
        self._in_tests = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        """Note what the test looks at."""
        a = dict(attrs)
        if tag == "body":
            self.body = a
        elif tag == "img":
            self.images.append(a.get("src") or "")
        elif tag == "table" and a.get("id") == "tests":
            self._in_tests = True
        elif tag == "tr" and self._in_tests and "data-test" in a:
            self.rows.append(a["data-test"] or "")
        elif tag == "a" and self._in_tests:
            self.links.append(a.get("href") or "")

    def handle_endtag(self, tag: str) -> None:
        """Leave the table of tests."""
        if tag == "table":
            self._in_tests = False


def parse(html: str) -> PageParser:
    """Parse a page."""
    parser = PageParser()
    parser.feed(html)
    return parser


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A results directory of 11 tests at a, b, c, d and o: every verdict, an error, invalid tests, recordings."""
    results = tmp_path_factory.mktemp("results")
    write_campaign(results)
    return results


@pytest.fixture(scope="module")
def page(campaign: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The report, written away from the results (so its links must be relative to where it is)."""
    out = tmp_path_factory.mktemp("site") / "nested" / "report.html"
    assert main(["harness", "report", str(campaign), "-o", str(out)]) == 0
    return out


class TestInChromium:
    """What a reader sees: the page in a browser."""

    def test_every_figure_loads_and_the_table_has_a_row_per_test(self, page: Path, tmp_path: Path) -> None:
        """Four figures (verdicts, scores, adaptation, plan quality) decode; one row per test, in id order."""
        probe = page.with_name("probe.html")
        probe.write_text(page.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"), encoding="utf-8")
        dom = parse(chromium_dom(probe, tmp_path / "profile"))
        assert dom.body.get("data-images") == "4"
        assert dom.body.get("data-images-loaded") == "4"
        assert all(src.startswith("data:image/png;base64,") for src in dom.images)
        expected = sorted([t[0] for t in CAMPAIGN] + [BROKEN])
        assert dom.rows == expected

    def test_recording_links_resolve_from_where_the_page_is(self, page: Path, campaign: Path) -> None:
        """Each ok run links its recording relative to the page; the broken run links none."""
        links = parse(page.read_text(encoding="utf-8")).links
        assert len(links) == 5 * 11 - 1
        for href in links:
            assert (page.parent / href).resolve().is_file(), href
        assert not any(f"{BROKEN}_c.mcap" in href for href in links)


class TestContent:
    """The page and ``--json`` say what the verdicts say."""

    def test_page_names_the_paper_and_the_error(self, page: Path) -> None:
        """The paper's 73 / 18 / 9 is beside ours, and the broken run's cause is listed."""
        html = page.read_text(encoding="utf-8")
        assert all(f"{x} %" in html for x in ("73", "18", "9"))
        assert "the simulator stopped answering" in html

    def test_json_prints_the_verdicts_and_aggregates(self, campaign: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """``--json``: every test with its verdicts, the aggregates by kind and plan quality; no page unless -o."""
        assert main(["harness", "report", str(campaign), "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["report"] == ""
        assert not (campaign / "report.html").exists()
        from arcus.runtime.evaluation.results import read_rows

        verdicts = {v.test: v.verdict("c") for v in judge(read_rows(campaign))}
        assert {t["test"]: t["systems"]["c"]["verdict"] for t in out["tests"]} == verdicts
        assert out["summary"]["systems"]["c"]["all"]["counts"] == {"pass": 3, "degraded": 2, "fail": 1}
        assert set(out["plan_quality"]) == {"c", "d"}

    def test_without_o_the_quality_figure_says_why(self, campaign: Path, tmp_path: Path) -> None:
        """A campaign run without level o gets three figures and a note instead of the plan-quality one."""
        results = tmp_path / "results"
        results.mkdir()
        lines = (campaign / "results.jsonl").read_text(encoding="utf-8").splitlines()
        kept = [line for line in lines if json.loads(line)["level"] != "o"]
        (results / "results.jsonl").write_text("\n".join(kept) + "\n", encoding="utf-8")
        assert main(["harness", "report", str(results)]) == 0
        html = (results / "report.html").read_text(encoding="utf-8")
        assert len(parse(html).images) == 3
        assert "No test was finished both by o and by c or d" in html


class TestBadInput:
    """A directory with no results, or a damaged row: one line, exit 2."""

    @pytest.mark.parametrize("content", [None, ""])
    def test_no_results(self, content: str | None, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """No results.jsonl, or an empty one."""
        if content is not None:
            (tmp_path / "results.jsonl").write_text(content, encoding="utf-8")
        assert main(["harness", "report", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1
        assert "no results" in err[0]
        assert not (tmp_path / "report.html").exists()

    def test_missing_directory(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """A path that does not exist."""
        assert main(["harness", "report", str(tmp_path / "nope")]) == 2
        assert "no such results directory" in capsys.readouterr().err

    def test_a_directory_as_the_page(self, campaign: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """``-o`` naming a directory is refused before anything is drawn."""
        assert main(["harness", "report", str(campaign), "-o", str(tmp_path)]) == 2
        assert "is a directory" in capsys.readouterr().err

    def test_a_damaged_row(self, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
        """A line that is not a row (not the last one, which a kill may have torn) names the file and line."""
        (tmp_path / "results.jsonl").write_text('{"test": 1}\n{"test": 2}\n', encoding="utf-8")
        assert main(["harness", "report", str(tmp_path)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1
        assert "results.jsonl: line 1: not a result row" in err[0]


class TestWhatThePageSays:
    """What the page says about the campaign and each test, read from its HTML."""

    def test_each_level_that_lost_tasks_says_why(self, page: Path) -> None:
        """A test where b lost tasks names b's outcome and reason in its row (not only the judged systems')."""
        html = page.read_text(encoding="utf-8")
        row = html[html.index('data-test="B10_EasyOP_EasyM3_EasyT2"') :]
        row = row[: row.index("</tr>")]
        assert "b: other-outcome: no plan: target l1 cannot be reached from l2" in row

    def test_the_page_dates_the_campaign_and_its_wall_time(self, page: Path) -> None:
        """The header gives the Arcus version, when the runs ended and the runs' wall time."""
        html = page.read_text(encoding="utf-8")
        meta = html[html.index('<p class="meta">') :]
        meta = meta[: meta.index("</p>")]
        assert "Arcus 0.1.0" in meta
        assert "last run ended 20" in meta
        assert "runs' own wall time" in meta

    def test_the_papers_row_is_labelled_beside_another_kind(self, tmp_path: Path) -> None:
        """A campaign without obstacle-only tests shows the paper's row labelled as another kind."""
        from report_rows import rows

        from arcus.runtime.evaluation.report import render_report

        battery = [r for r in rows() if r.perturbation_kind in ("battery", "none") and "BP" in r.test]
        html = render_report(battery, tmp_path, tmp_path)
        assert "obstacle only: not a kind this campaign ran" in html
        full = render_report(rows(), tmp_path, tmp_path)
        assert "not a kind this campaign ran" not in full
