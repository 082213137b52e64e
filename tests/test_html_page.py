"""The HTML leaderboard page (``leaderboard/index.html``) and the board's per-task figures.

The page is rendered in real headless Chromium (Debian's ``chromium-headless-shell``): ``--dump-dom`` after its
script ran (under the page's own Content-Security-Policy) shows the tables, a click on a column header sorts
one (a harness copy of the page clicks the header buttons), the ``#sort=`` address sorts one, outsiders'
strings print as text, the figures load, and ``--screenshot`` draws the page. Without Chromium these tests
fail, naming the package (``make`` installs it where missing)."""

from __future__ import annotations

import base64
import hashlib
import re
import shutil
import struct
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from png_helpers import PNG_SIGNATURE, read_png

from barc_bench.benchmark import html as board_html
from barc_bench.benchmark.page import (
    UNRANKED,
    build_details,
    group_by_task,
    load_board,
)
from barc_bench.benchmark.results import read_all
from barc_bench.benchmark.taskplots import board_figures, figure_file, task_figure
from barc_bench.cli import main
from barc_bench.spec import load_spec
from barc_bench.viz import board as board_viz

REPO = Path(__file__).resolve().parent.parent
FIXTURES = Path(__file__).parent / "fixtures" / "leaderboard_results"
CHROMIUM_DEB = "chromium-headless-shell"
CANDIDATES = ("chromium-headless-shell", "/usr/lib/chromium/chromium-headless-shell", "chromium", "chromium-browser")
SCREENSHOT = (2000, 1280)  # (height, width) of leaderboard/index.png
FIGURE_SHAPE = (round(board_viz.SIZE[1] * board_viz.DPI), round(board_viz.SIZE[0] * board_viz.DPI))


def chromium() -> str:
    """The headless Chromium to drive; a missing one fails the test with the package to install."""
    for name in CANDIDATES:
        found = shutil.which(name)
        if found:
            return found
    pytest.fail(
        f"headless Chromium not found (tried {', '.join(CANDIDATES)}): install the Debian package {CHROMIUM_DEB} "
        f"(apt-get install -y {CHROMIUM_DEB}; `make` installs it where missing)"
    )


def run_chromium(profile: Path, url: str, *flags: str) -> str:
    """Chromium's stdout for ``url`` with ``flags``, after the page's scripts ran (virtual time)."""
    cmd = [
        chromium(),
        "--headless",
        "--no-sandbox",  # root in containers and CI
        "--disable-gpu",
        "--hide-scrollbars",
        "--no-first-run",
        "--disable-extensions",
        f"--user-data-dir={profile}",
        "--run-all-compositor-stages-before-draw",
        "--virtual-time-budget=5000",
        *flags,
        url,
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, f"chromium failed ({done.returncode}): {done.stderr[-2000:]}"
    return done.stdout


def dump_dom(profile: Path, page: Path, fragment: str = "") -> str:
    dom = run_chromium(profile, page.as_uri() + fragment, "--dump-dom")
    assert "<html" in dom, dom[-500:]
    return dom


class Tables(HTMLParser):
    """Every table of a DOM by id: the header texts and the rows' cell texts; the root's attributes."""

    def __init__(self, dom: str) -> None:
        super().__init__()
        self.tables: dict[str, dict[str, list]] = {}
        self.root: dict[str, str | None] = {}
        self.heads: dict[str, list[str | None]] = {}
        self._table: str | None = None
        self._cell: list[str] | None = None
        self._row: list[str] | None = None
        self._section = ""
        self.feed(dom)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "html":
            self.root = a
        elif tag == "table":
            self._table = a.get("id") or ""
            self.tables[self._table] = {"head": [], "rows": []}
            self.heads[self._table] = []
        elif tag in ("thead", "tbody"):
            self._section = tag
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
            if tag == "th":
                self.heads[self._table or ""].append(a.get("aria-sort"))

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append(" ".join("".join(self._cell).split()).replace(" \u2195", "").strip())
            self._cell = None
        elif tag == "tr" and self._row is not None and self._table is not None:
            key = "head" if self._section == "thead" else "rows"
            if key == "head":
                self.tables[self._table]["head"] = self._row
            else:
                self.tables[self._table]["rows"].append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None

    def column(self, table: str, name: str) -> list[str]:
        t = self.tables[table]
        i = t["head"].index(name)
        return [r[i] for r in t["rows"]]


@pytest.fixture(scope="module")
def board(tmp_path_factory) -> Path:
    """``barc-bench leaderboard`` on the fixture results: the folder with README.md, details.md, index.html and
    figures/."""
    root = tmp_path_factory.mktemp("board")
    shutil.copytree(FIXTURES, root / "results")
    out = root / "leaderboard" / "README.md"
    assert main(["leaderboard", "--results-dir", str(root / "results"), "--out", str(out)]) == 0
    return out.parent


@pytest.fixture()
def profile(tmp_path) -> Path:
    return tmp_path / "chromium-profile"


def test_the_page_renders_in_headless_chromium(board, profile):
    dom = dump_dom(profile, board / "index.html")
    t = Tables(dom)
    assert t.root.get("data-sorter") == "ready"  # the page's own script ran under its Content-Security-Policy
    assert {"rank-Car", "unranked-Car", "provenance-Car", "unranked-PlanarQuad", "rank-all-tasks"} <= set(t.tables)
    head = t.tables["rank-Car"]["head"]
    assert head[:5] == ["Rank", "Method", "Seeds", "Success mean [95% CI]", "Success IQM [95% CI]"]
    assert t.column("rank-Car", "Method") == ["barc", "random"]  # ranked best first
    assert t.column("rank-Car", "Rank") == ["1", "2"]
    # the fixture's `none` has 2 of Car's 5 seeds: listed apart, unranked, and in no comparison
    assert t.column("unranked-Car", "Method") == ["none"] and t.column("unranked-Car", "Rank") == [UNRANKED]
    assert "Commit" in t.tables["provenance-Car"]["head"] and "Commit" not in head
    for task in ("Car", "PlanarQuad"):
        assert f'<img src="{figure_file(task)}"' in dom and (board / figure_file(task)).is_file()
    assert '<td class="num" data-num="10.0">10</td>' in dom.split('id="rank-all-tasks"')[1]  # runs: a number


def _harness(page: Path, script: str) -> Path:
    """A copy of the page that runs ``script`` after the page's own (allowed by hash in its policy)."""
    text = page.read_text()
    digest = base64.b64encode(hashlib.sha256(script.encode()).digest()).decode()
    text, n = re.subn(r"script-src ('sha256-[^']+')", rf"script-src \1 'sha256-{digest}'", text)
    assert n == 1
    out = page.with_name("harness.html")
    out.write_text(text.replace("</body>", f"<script>{script}</script></body>"))
    return out


CLICK = """
function press(table, column, times) {
  var th = Array.prototype.find.call(document.querySelectorAll("#" + table + " thead th"), function (h) {
    return h.textContent.indexOf(column) === 0;
  });
  for (var i = 0; i < times; i++) th.querySelector("button").click();
}
press("rank-Car", "Success mean", 1);
press("unranked-PlanarQuad", "Method", 2);
window.addEventListener("load", function () {
  document.documentElement.setAttribute("data-images", Array.prototype.map.call(document.images, function (im) {
    return im.naturalWidth;
  }).join(","));
});
""".strip()


def test_a_click_on_a_header_sorts_its_table(board, profile):
    t = Tables(dump_dom(profile, _harness(board / "index.html", CLICK)))
    # one click: ascending by the number (random's 0.300 before barc's 0.964), the header says so
    assert t.column("rank-Car", "Method") == ["random", "barc"]
    assert t.heads["rank-Car"][3] == "ascending" and t.heads["rank-Car"][0] == "none"
    # two clicks: descending; names sort as text
    methods = t.column("unranked-PlanarQuad", "Method")
    assert methods == sorted(methods, reverse=True) and len(methods) == 2
    assert t.heads["unranked-PlanarQuad"][1] == "descending"
    # untouched tables keep the rank order, and every figure loaded (a picture of the figure's width)
    assert t.column("provenance-Car", "Method") == ["barc", "random", "none"]
    widths = [int(w) for w in t.root["data-images"].split(",")]
    assert widths == [FIGURE_SHAPE[1]] * 2


def test_the_address_can_sort_a_table(board, profile):
    t = Tables(dump_dom(profile, board / "index.html", "#sort=rank-Car:3:asc"))
    assert t.column("rank-Car", "Method") == ["random", "barc"]
    t = Tables(dump_dom(profile, board / "index.html", "#sort=rank-Car:0:desc"))
    assert t.column("rank-Car", "Rank") == ["2", "1"]


def test_a_screenshot_of_the_page(board, profile, tmp_path):
    shot = tmp_path / "page.png"
    run_chromium(profile, (board / "index.html").as_uri(), "--window-size=1280,1600", f"--screenshot={shot}")
    read_png(shot, (1600, 1280))


# -- outsiders' strings -------------------------------------------------------------------------------
EVIL = "https://x.org/a) <img src=x onerror=\"document.documentElement.setAttribute('data-pwned', 1)\">"


def _outside(seed: int, source: str, method: str) -> dict:
    r = {**read_all(FIXTURES)["Car"][1], "seed": seed, "method": method, "curriculum": "external"}
    for key in ("iterations_to_solve", "frames_to_solve", "total_iterations", "wall_time", "budget", "run_dir"):
        r.pop(key, None)
    r["agent"] = {"format": "onnx", "policy_file": f"x{seed}.onnx", "source": source, "declared": {"frames": 1}}
    return r


def test_outsiders_strings_print_as_text(tmp_path, profile):
    records = {"Car": [_outside(s, EVIL, "evil<script>alert(1)</script>") for s in range(5)]}
    records["Car"] += [_outside(s, "javascript:alert(1)", "js") for s in range(5)]
    page = tmp_path / "index.html"
    page.write_text(board_html.build_html(records))
    text = page.read_text()
    assert "<img src=x" not in text and "<script>alert" not in text and 'href="javascript:' not in text
    dom = dump_dom(profile, page)
    t = Tables(dom)
    assert "data-pwned" not in t.root and t.root.get("data-sorter") == "ready"  # no injected handler ran
    assert "<img src=" not in dom.split('<section id="task-Car">')[1].split("<figure>")[0]
    runs = t.column("provenance-Car", "Runs")
    assert runs[0] == EVIL and runs[1] == "javascript:a"  # shown as text (a non-URL: its first 12 characters)
    assert "evil<script>alert(1)</script>" in t.column("rank-Car", "Method")


def test_the_pages_policy_stops_injected_markup_too(board, tmp_path, profile):
    """The second wall: markup that got past the escaping would still not run (the policy allows the page's own
    script only); without the policy, the same markup runs (so the check can see it)."""
    text = (board / "index.html").read_text().replace("<main>", f"<main>{EVIL.split(') ', 1)[1]}")
    (tmp_path / "walled.html").write_text(text)
    (tmp_path / "open.html").write_text(re.sub(r'<meta http-equiv="Content-Security-Policy"[^>]*>', "", text))
    assert "data-pwned" not in Tables(dump_dom(profile, tmp_path / "walled.html")).root
    assert "data-pwned" in Tables(dump_dom(profile, tmp_path / "open.html")).root


def test_the_markdown_reader_emits_only_safe_markup():
    md = board_html.md_inline
    assert md("`a<b`") == "<code>a&lt;b</code>"
    assert md("[x](https://x.org/a_b)") == '<a href="https://x.org/a_b">x</a>'
    assert md("[x](runs/Car/barc)") == '<a href="runs/Car/barc">x</a>'
    assert md("[x](javascript:alert)") == "x" and md("[x](data:text/html,hi)") == "x"  # no link: its text only
    assert md("[x](javascript:alert(1))") == "[x](javascript:alert(1))"  # not a link at all: as it stands
    assert md("**a** \\<img\\> *b* &amp; <i>") == "<strong>a</strong> &lt;img&gt; <em>b</em> &amp; &lt;i&gt;"
    assert board_html.md_plain("`a` [b](c) \\_") == "a b _"
    sort = board_html.sort_number
    assert sort("0.252 [0.098, 0.412]") == 0.252 and sort("=3") == 3.0 and sort("4,096,000 (declared)") == 4096000
    assert sort("2026-12-15") is None and sort("—") is None and sort("`barc`") is None and sort("1 of 5") == 1


# -- the figures ---------------------------------------------------------------------------------------
@pytest.mark.filterwarnings("ignore::FutureWarning")  # arch's, on rliable's RandomState
def test_figure_numbers_match_rliable():
    from rliable import library, metrics

    by_task = group_by_task(read_all(FIXTURES))
    fig = task_figure(load_spec("Car"), by_task["Car"])
    assert fig.methods == ("barc", "random", "none") and fig.ranks["none"] == UNRANKED
    assert [(p.better, p.worse) for p in fig.improvement] == [("barc", "random")]  # ranked methods only
    success = {m: np.array([r["success_rate"] for r in rs]) for m, rs in by_task["Car"].items()}
    for m, s in success.items():
        assert fig.iqm[m][0] == pytest.approx(metrics.aggregate_iqm(s[:, None]))
        assert fig.iqm[m][1] <= fig.iqm[m][0] <= fig.iqm[m][2]
    taus = np.asarray(fig.taus)
    ref = library.create_performance_profile({m: s[:, None] for m, s in success.items()}, taus, reps=1)[0]
    for m in success:
        np.testing.assert_allclose(fig.profile[m].point, ref[m])
        assert np.all(np.asarray(fig.profile[m].low) <= fig.profile[m].point)
    (p,) = fig.improvement
    assert p.point == pytest.approx(
        metrics.probability_of_improvement(success["barc"][:, None], success["random"][:, None])
    )
    # rliable's intervals, by its own bootstrap (other draws: close, not equal)
    rng = np.random.RandomState(0)
    _, cis = library.get_interval_estimates(
        {"barc": success["barc"][:, None]}, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=4000, random_state=rng
    )
    assert fig.iqm["barc"][1:] == pytest.approx((cis["barc"][0][0], cis["barc"][1][0]), abs=0.02)
    pair = [success["barc"][:, None], success["random"][:, None]]
    _, cis = library.get_interval_estimates(
        {"p": pair}, lambda x, y: np.array([metrics.probability_of_improvement(x, y)]), reps=4000, random_state=rng
    )
    assert (p.low, p.high) == pytest.approx((cis["p"][0][0], cis["p"][1][0]), abs=0.05)


def _chunks(png: bytes) -> list[str]:
    assert png[:8] == PNG_SIGNATURE
    out, at = [], 8
    while at < len(png):
        (n,) = struct.unpack(">I", png[at : at + 4])
        out.append(png[at + 4 : at + 8].decode())
        at += 12 + n
    return out


def test_figures_are_deterministic_pictures(board):
    figures = board_figures(group_by_task(read_all(FIXTURES)))
    png = board_viz.render(figures[0])
    assert board_viz.render(figures[0]) == png == (board / figure_file("Car")).read_bytes()
    assert set(_chunks(png)) <= {"IHDR", "pHYs", "IDAT", "IEND"}  # no time, no software version
    for task in ("Car", "PlanarQuad"):
        read_png(board / figure_file(task), FIGURE_SHAPE)


def test_the_command_rebuilds_byte_identical_files_and_drops_stale_figures(board, tmp_path):
    copy = tmp_path / "leaderboard"
    shutil.copytree(board, copy)
    (copy / "figures" / "board_Gone.png").write_bytes(b"old")
    (copy / "figures" / "other.png").write_bytes(b"not ours")
    before = {p.name: p.read_bytes() for p in copy.rglob("*") if p.is_file() and p.name != "board_Gone.png"}
    assert main(["leaderboard", "--results-dir", str(board.parent / "results"), "--out", str(copy / "README.md")]) == 0
    after = {p.name: p.read_bytes() for p in copy.rglob("*") if p.is_file()}
    assert after == before


# -- the committed board -------------------------------------------------------------------------------
def test_committed_html_page_and_figures_match_the_committed_results():
    root = REPO / "leaderboard"
    records, verified, bound = load_board(root / "results")
    assert (root / "index.html").read_text() == board_html.build_html(records, verified, bound=bound)
    assert (root / "details.md").read_text() == build_details(records, verified, bound=bound)
    tasks = sorted(group_by_task(records))
    for task in tasks:
        read_png(root / figure_file(task), FIGURE_SHAPE)
    ours = sorted(p.name for p in (root / "figures").glob(f"{board_viz.PREFIX}*.png"))
    assert ours == sorted(Path(figure_file(t)).name for t in tasks)  # no stale figure
    read_png(root / "index.png", SCREENSHOT)  # the committed page's screenshot (the html module says how)
