"""The app in a real browser (Playwright + Debian's Chromium): the numbers it shows,
inline errors, tuning with progress, downloads, two tabs at once, no console errors.
Screenshots of the main states go to docs/app/ (linked from docs/app.md)."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("fastapi")
pytest.importorskip("uvicorn")
playwright = pytest.importorskip("playwright.sync_api")

from deadtime.app.server import LocalApp, background_server  # noqa: E402
from tests.app.browser import Console, chromium, open_page, settle  # noqa: E402

SHOTS = Path(__file__).resolve().parents[2] / "docs" / "app"

pytestmark = pytest.mark.skipif(chromium() is None,
                                reason="no Chromium on this machine (apt-get install chromium)")


@pytest.fixture(scope="module")
def running() -> Iterator[LocalApp]:
    with background_server() as app:
        yield app


@pytest.fixture(scope="module")
def url(running: LocalApp) -> str:
    """The address the server printed, with its token (what a user opens)."""
    assert "?token=" in running.url
    return running.url


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with playwright.sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium(), args=["--no-sandbox"])
        yield b
        b.close()


def _gains(page: Any) -> dict[str, float]:
    names = page.evaluate("window.deadtime.structures[document.getElementById('structure')"
                          ".value].gains")
    return {n: float(page.input_value(f"#gain-{n}")) for n in names}


def _simulated_f(capsys: pytest.CaptureFixture[str], plant: str, gains: dict[str, float]) -> float:
    from deadtime.cli import main

    text = ",".join(f"{k}={v!r}" for k, v in gains.items())
    assert main(["simulate", "--plant", plant, "--structure", "msp-pipd", "--gains", text,
                 "--weights", "10,1", "--json"]) == 0
    return float(json.loads(capsys.readouterr().out)["F"])


def test_a_gain_change_redraws_the_response_and_shows_the_f_of_deadtime_simulate(
        browser: Any, url: str, capsys: pytest.CaptureFixture[str]) -> None:
    page, console = open_page(browser, url)
    SHOTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(SHOTS / "start.png"), full_page=True)
    before = page.evaluate("document.getElementById('plot-y').data[1].y")
    f_before = float(page.get_attribute("#F", "data-value"))
    page.fill("#gain-Kp1", "0.45")
    page.fill("#gain-Kd", "1.5")
    settle(page)
    after = page.evaluate("document.getElementById('plot-y').data[1].y")
    shown = float(page.get_attribute("#F", "data-value"))
    assert after != before and shown != f_before
    expected = _simulated_f(capsys, "G2", _gains(page))
    assert shown == pytest.approx(expected, rel=1e-6)
    assert page.inner_text("#interval").startswith("[")
    assert console.errors == []
    page.close()


def test_a_bad_plant_is_shown_inline_and_the_server_keeps_answering(
        browser: Any, url: str, capsys: pytest.CaptureFixture[str]) -> None:
    page, console = open_page(browser, url)
    page.fill("#plant", "exp(-5s)/(s+1")
    settle(page)
    assert "cannot parse plant" in page.inner_text("#plant-error")
    assert "invalid" in (page.get_attribute("#plant", "class") or "")
    assert "stale" in (page.get_attribute("#results", "class") or "")  # last valid loop
    assert page.is_visible("text=what is shown is the last valid loop")
    page.screenshot(path=str(SHOTS / "error.png"), full_page=True)
    page.fill("#plant", "G1")
    settle(page)
    assert page.inner_text("#plant-error") == ""
    assert "stale" not in (page.get_attribute("#results", "class") or "")
    from deadtime.cli import main

    text = ",".join(f"{k}={v!r}" for k, v in _gains(page).items())
    assert main(["simulate", "--plant", "G1", "--structure", "msp-pipd", "--gains", text,
                 "--weights", "10,1", "--json"]) == 0
    expected = float(json.loads(capsys.readouterr().out)["F"])
    assert float(page.get_attribute("#F", "data-value")) == pytest.approx(expected, rel=1e-6)
    assert [e for e in console.errors] == []
    page.close()


def test_a_delay_range_draws_the_loop_at_its_ends_with_their_f(
        browser: Any, url: str, capsys: pytest.CaptureFixture[str]) -> None:
    from deadtime.cli import main

    page, console = open_page(browser, url)
    page.fill("#delay_range", "-20%:+30%")
    settle(page)
    names = page.evaluate("document.getElementById('plot-y').data.map((t) => t.name)")
    assert names[:2] == ["r", "y"] and len(names) == 4
    text = ",".join(f"{k}={v!r}" for k, v in _gains(page).items())
    for name, theta, share in zip(names[2:], (4.0, 6.5), ("-20", "+30"), strict=True):
        assert name.startswith(f"θ = {theta:g} s ({share} %) F ")
        # the F it shows is what `deadtime simulate` gives at that constant delay
        assert main(["simulate", "--plant", "G2", "--structure", "msp-pipd", "--gains", text,
                     "--weights", "10,1", "--plant-delay-profile", f"constant:value={theta}",
                     "--json"]) == 0
        expected = float(json.loads(capsys.readouterr().out)["F"])
        assert float(name.rsplit("F ", 1)[1]) == pytest.approx(expected, rel=1e-3)  # 4 digits
    assert len(page.evaluate("document.getElementById('plot-u').data")) == 3
    page.fill("#delay_range", "6:4")
    settle(page)
    assert "inverted" in page.inner_text("[data-error-for='delay_range']")
    page.fill("#delay_range", "")
    settle(page)
    assert page.inner_text("[data-error-for='delay_range']") == ""
    assert len(page.evaluate("document.getElementById('plot-y').data")) == 2
    assert console.errors == []
    page.close()


def _tune(page: Any, iterations: int = 6, pop: int = 10) -> None:
    page.fill("#iterations", str(iterations))
    page.fill("#pop_size", str(pop))
    page.click("#tune")


def _wait_tuned(page: Any, timeout: float = 120_000) -> None:
    page.wait_for_function("document.getElementById('tune-status').textContent"
                           ".startsWith('tuned')", timeout=timeout)


def test_a_tuning_advances_its_progress_bar_and_loads_its_result(
        browser: Any, url: str, tmp_path: Path) -> None:
    from deadtime.tuning.record import load_tuned

    page, console = open_page(browser, url)
    page.fill("#delay_range", "-10%:10%")
    _tune(page, iterations=40, pop=25)
    _wait_tuned(page)
    settle(page)
    shown = page.evaluate("window.deadtime.progressShown")
    # the bar was set to each iteration in turn as its progress arrived
    assert shown == sorted(shown) and shown[-1] == 40 and len(set(shown) - {0, 40}) >= 30
    assert page.evaluate("document.getElementById('progress').value") == 40
    assert page.evaluate("window.deadtime.convergence.length") >= 30
    with page.expect_download() as info:
        page.click("#dl-result")
    path = tmp_path / "result.json"
    info.value.save_as(str(path))
    tuned = load_tuned(path)
    assert tuned.gains == pytest.approx(_gains(page), rel=1e-12)
    assert tuned.delay_range == pytest.approx((4.5, 5.5))
    page.screenshot(path=str(SHOTS / "tuned.png"), full_page=True)
    assert console.errors == []
    page.close()


def test_two_pages_tune_at_once_and_both_finish(browser: Any, url: str) -> None:
    one, c1 = open_page(browser, url)
    two, c2 = open_page(browser, url)
    two.fill("#plant", "G3")
    settle(two)
    _tune(one, iterations=10)
    _tune(two, iterations=10)
    # the other page still redraws while both tune
    one.fill("#gain-Kc2", "0.01")
    settle(one)
    _wait_tuned(one)
    _wait_tuned(two)
    assert one.evaluate("window.deadtime.session") != two.evaluate("window.deadtime.session")
    assert two.input_value("#plant") == "G3" and one.input_value("#plant") == "G2"
    assert c1.errors == [] and c2.errors == []
    one.close()
    two.close()


def test_closing_a_tab_stops_its_tuning(browser: Any, url: str, running: LocalApp) -> None:
    sessions = running.state.sessions
    page, _ = open_page(browser, url)
    sid = page.evaluate("window.deadtime.session")
    _tune(page, iterations=2000, pop=30)
    page.wait_for_function("document.getElementById('progress').value >= 1", timeout=60_000)
    job = sessions[sid].job
    assert job is not None and not job.finished
    page.close()
    for _ in range(200):
        if sid not in sessions and job.finished:
            break
        time.sleep(0.05)
    assert sid not in sessions and job.finished


def test_the_token_leaves_the_address_bar_and_a_tab_over_the_limit_is_told_why(
        browser: Any) -> None:
    from deadtime.app.limits import Limits

    with background_server(limits=Limits(max_sessions=1)) as app:
        bare = browser.new_page()
        assert bare.goto(app.url.split("?")[0]).status == 403  # no token: no page
        assert "needs the app's token" in bare.inner_text("h1")
        bare.close()
        page, console = open_page(browser, app.url)
        assert "token" not in page.url  # exchanged for the cookie
        extra = browser.new_page()  # another context: it opens the printed URL too
        extra_console = Console(extra)
        extra.goto(app.url)
        extra.wait_for_function("!document.getElementById('page-error').hidden",
                                timeout=30_000)
        assert "1 tab is open" in extra.inner_text("#page-error")
        assert "--max-sessions" in extra.inner_text("#page-error")
        assert extra.inner_text("#status") == "not connected"
        page.fill("#gain-Kp1", "0.4")  # the first tab is served as before
        settle(page)
        assert console.errors == [] and extra_console.errors == []
        extra.close()
        page.close()


@pytest.mark.slow
def test_design_from_this_data_recommends_what_deadtime_design_does(
        browser: Any, url: str, tmp_path: Path) -> None:
    from deadtime.design import DesignSettings, design_fit
    from deadtime.identify import identify_record, load_csv
    from tests.test_data_to_controller import _bump_test

    csv = tmp_path / "bump.csv"
    _bump_test(csv)
    page, console = open_page(browser, url)
    page.click("summary:has-text('identify from a CSV record')")
    page.set_input_files("#csv", str(csv))
    page.click("#design")
    fit = identify_record(load_csv(csv), "auto")
    expected = design_fit(fit, DesignSettings(price_ms=()))  # as the command computes it
    assert expected.pick is not None
    page.wait_for_selector("#design-pick", timeout=600_000)
    assert page.text_content("#design-pick") == f"recommended: {expected.pick.label}"
    assert page.input_value("#plant") == fit.expression
    rows = page.eval_on_selector_all("#design-table tr", "rs => rs.length")
    assert rows == 1 + len(expected.order)
    with page.expect_download() as info:
        page.click("#design-result a[download='design-controller.json']")
    path = tmp_path / "controller.json"
    info.value.save_as(str(path))
    assert json.loads(path.read_text())["gains"] == expected.pick.tuned.gains
    settle(page)  # the pick is loaded into the page, as designed
    assert page.input_value("#structure") == expected.pick.tuned.structure.key
    assert _gains(page) == pytest.approx(expected.pick.tuned.gains, rel=1e-12)
    page.screenshot(path=str(SHOTS / "design.png"), full_page=True)
    assert console.errors == []
    page.close()
