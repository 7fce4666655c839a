"""The studio page in a real browser: Debian's headless Chromium driven by Selenium through
Debian's chromedriver (nothing downloaded at test time; `.ci/run` installs both). The trainer's
whole fit once with the mouse and once by keyboard alone, a screenshot of each step in the
test's temporary folder (copied to $STUDIO_SCREENSHOTS when that is set), and an accessibility
pass: axe-core's rules plus our own checks of names, focus order and text alternatives."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

CHROMIUM, DRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
if not (CHROMIUM.exists() and DRIVER.exists()):
    pytest.skip(
        "Debian's chromium and chromium-driver are not installed "
        "(apt-get install chromium chromium-driver)",
        allow_module_level=True,
    )
pytest.importorskip("selenium", reason="selenium (the test extra) is not installed")
pytest.importorskip("uvicorn", reason="the studio extra (uvicorn) is not installed")

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.remote.webdriver import WebDriver  # noqa: E402
from selenium.webdriver.remote.webelement import WebElement  # noqa: E402
from selenium.webdriver.support.ui import Select  # noqa: E402

from feedback.profile import load_feedback_profile  # noqa: E402

FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--autoplay-policy=no-user-gesture-required",
    "--disable-dev-shm-usage",  # containers give /dev/shm little room
    "--window-size=1400,1600",
)


@pytest.fixture(scope="module")
def studio(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    from app.studio.serve import background
    from app.studio.server import StudioConfig, create_app

    root = tmp_path_factory.mktemp("studio-browser")
    cfg = StudioConfig(walks=root / "walks", profiles=root / "profiles", work=root / "work")
    app = create_app(cfg, allowed_hosts=["127.0.0.1", "localhost"])  # as `assist studio`
    with background(app) as base:
        yield {"url": f"{base}/", "profiles": cfg.profiles}
    app.state.studio.queue.close()


@pytest.fixture()
def browser(tmp_path: Path) -> Iterator[WebDriver]:
    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    for flag in (*FLAGS, f"--user-data-dir={tmp_path / 'chromium-profile'}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(str(DRIVER)), options=opts)
    driver.set_script_timeout(30)
    yield driver
    driver.quit()


def _until(what: Callable[[], Any], timeout_s: float = 90.0, why: str = "") -> Any:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            got = what()
        except Exception:  # the element is not there yet
            got = None
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {why or what}")


def _shown(driver: WebDriver, element_id: str, timeout_s: float) -> WebElement:
    """The element once it is displayed."""
    el = driver.find_element(By.ID, element_id)
    _until(el.is_displayed, timeout_s, element_id)
    return el


class Shots:
    def __init__(self, driver: WebDriver, folder: Path) -> None:
        self.driver, self.folder, self.n = driver, folder, 0

    def __call__(self, name: str) -> Path:
        self.n += 1
        path = self.folder / f"{self.n:02d}-{name}.png"
        self.driver.save_screenshot(str(path))
        if os.environ.get("STUDIO_SCREENSHOTS"):
            out = Path(os.environ["STUDIO_SCREENSHOTS"])
            out.mkdir(parents=True, exist_ok=True)
            shutil.copy(path, out / path.name)
        return path


def _open(driver: WebDriver, url: str) -> None:
    driver.get(url)
    _until(lambda: driver.execute_script("return document.body.dataset.ready"), 30, "the page")
    assert not driver.find_element(By.ID, "alert").is_displayed()


def _field(driver: WebDriver, side: str, path: str) -> WebElement:
    return driver.find_element(By.ID, f"{side}-f-{path.replace('.', '-')}")


def _keys(driver: WebDriver, *keys: str) -> None:
    """Keys pressed on whatever has the focus, as a person types."""
    ActionChains(driver).send_keys(*keys).perform()


def _retype(driver: WebDriver, value: str) -> None:
    """Select all of the focused field and type `value` over it, by keyboard."""
    ActionChains(driver).key_down(Keys.CONTROL).send_keys("a").key_up(Keys.CONTROL).perform()
    _keys(driver, value)


def _set(el: WebElement, value: str) -> None:
    el.send_keys(Keys.CONTROL, "a")
    el.send_keys(value)


def _rendered(driver: WebDriver, side: str) -> None:
    _until(
        lambda: (
            driver.find_element(By.ID, f"{side}-state").text.startswith("Rendered")
            and driver.find_element(By.ID, f"{side}-result").is_displayed()
        ),
        why=f"render {side}",
    )


def _shortest_lead(driver: WebDriver, side: str) -> float:
    text = driver.find_element(By.ID, f"{side}-stat-warnings").text
    return float(text.split("shortest lead ")[1].split(" m")[0])


def _first_curb_lead(driver: WebDriver, side: str) -> float:
    """The lead of the first curb warning on a side's timeline (its mark's accessible name)."""
    marks = driver.find_elements(By.CSS_SELECTOR, f"#{side}-timeline button.mark")
    name = next(m.accessible_name for m in marks if "curb warning" in (m.accessible_name or ""))
    return float(name.split("lead ")[1].split(" m")[0])


def _axe(driver: WebDriver) -> list[dict[str, Any]]:
    import axe_selenium_python

    script = Path(axe_selenium_python.__file__).parent / "node_modules/axe-core/axe.min.js"
    driver.execute_script(script.read_text(encoding="utf-8"))
    res = driver.execute_async_script(
        "const done = arguments[arguments.length - 1]; axe.run().then(r => done(r.violations));"
    )
    return list(res)


def _own_accessibility_checks(driver: WebDriver) -> None:
    """Every visible control has an accessible name; no positive tabindex; images have alt;
    the page has a language and one h1."""
    assert driver.find_element(By.TAG_NAME, "html").get_attribute("lang") == "en"
    assert len(driver.find_elements(By.TAG_NAME, "h1")) == 1
    unnamed = [
        el.get_attribute("id") or el.tag_name
        for el in driver.find_elements(By.CSS_SELECTOR, "input, select, button, textarea, video")
        if el.is_displayed() and not (el.accessible_name or "").strip()
    ]
    assert unnamed == []
    positive = driver.execute_script(
        "return [...document.querySelectorAll('[tabindex]')].filter(e => e.tabIndex > 0).map(e => e.id)"
    )
    assert positive == []
    for img in driver.find_elements(By.TAG_NAME, "img"):
        assert img.get_attribute("alt") is not None


def test_a_trainer_fits_a_profile_in_the_page(
    studio: dict[str, Any], browser: WebDriver, tmp_path: Path
) -> None:
    shot = Shots(browser, tmp_path)
    _open(browser, studio["url"])
    shot("open")
    violations = _axe(browser)
    assert violations == [], [
        (v["id"], v["help"], [n["target"] for n in v["nodes"]]) for v in violations
    ]
    _own_accessibility_checks(browser)

    # No terminal needed for a walk either: make a synthetic one in the page.
    browser.find_element(By.CSS_SELECTOR, "#synth summary").click()
    Select(browser.find_element(By.ID, "synth-camera")).select_by_value("glasses")
    _set(browser.find_element(By.ID, "synth-seconds"), "2")
    browser.find_element(By.ID, "synth-make").click()
    _until(lambda: "Made" in browser.find_element(By.ID, "synth-state").text, 60, "the walk")
    assert Select(browser.find_element(By.ID, "walk")).first_selected_option.get_attribute(
        "value"
    ) == ("synth-glasses-3")
    shot("synthetic-walk")
    Select(browser.find_element(By.ID, "walk")).select_by_value("sample")
    assert "sample" in browser.find_element(By.ID, "walk-info").text
    # An invalid value is refused with the schema's message, before anything runs.
    warn = _field(browser, "A", "warn_m")
    _set(warn, "50")
    err = _shown(browser, "A-form-error", 10)
    assert "'warn_m' = 50.0 m is out of range; allowed 0.5 to 15.0 m" in err.text
    assert warn.get_attribute("aria-invalid") == "true"
    assert not browser.find_element(By.ID, "A-render").is_enabled()
    shot("invalid-value")
    # A warns earlier (6 m), B keeps the preset's 3 m.
    _set(warn, "6")
    _until(lambda: browser.find_element(By.ID, "A-render").is_enabled(), 10, "a valid form")
    browser.find_element(By.ID, "A-render").click()
    browser.find_element(By.ID, "B-render").click()  # asked while A runs: queued, not lost
    _rendered(browser, "A")
    marks = browser.find_elements(By.CSS_SELECTOR, "#A-timeline button.mark")
    curb = [m for m in marks if "curb warning" in (m.accessible_name or "")]
    assert curb and "lead" in curb[0].accessible_name
    shot("rendered-A")
    _rendered(browser, "B")
    # the curb is first warned from farther away (later warnings are the same curb again,
    # once it re-arms, so the shortest lead says less); the stat line shows the shortest
    assert _first_curb_lead(browser, "A") > _first_curb_lead(browser, "B") + 1.0
    assert _shortest_lead(browser, "B") == _first_curb_lead(browser, "B")  # B warns it once
    # Watch and listen in sync: a cue mark seeks video and sound; playing keeps them together.
    curb[0].click()
    t_cue = float(curb[0].get_attribute("data-t"))
    times = browser.execute_script(
        "return [document.getElementById('A-video').currentTime, document.getElementById('A-audio').currentTime]"
    )
    assert abs(times[0] - t_cue) < 0.15 and abs(times[1] - t_cue) < 0.15
    browser.find_element(By.ID, "A-play").click()
    _until(lambda: browser.find_element(By.ID, "A-caption").text, 10, "a caption")
    time.sleep(1.0)
    v, a = browser.execute_script(
        "const v = document.getElementById('A-video'), a = document.getElementById('A-audio');"
        "return [v.currentTime, a.currentTime]"
    )
    assert v > t_cue + 0.3 and abs(v - a) < 0.3, (v, a)
    shot("playing-A")
    browser.find_element(By.ID, "A-play").click()  # pause
    # Compare A/B: the diff figures as a table and a plot.
    table = _shown(browser, "compare-table", 20)
    assert "min warning lead (m)" in table.text and "cues_per_minute" in table.text
    assert browser.find_element(By.ID, "compare-plot").find_elements(By.TAG_NAME, "rect")
    browser.execute_script("document.getElementById('compare').scrollIntoView()")
    shot("compare")
    # Save, then ask before overwriting the trainer's own file.
    name = browser.find_element(By.ID, "A-name")
    _set(name, "anna")
    browser.find_element(By.ID, "A-save").click()
    saved = studio["profiles"] / "anna.yaml"
    _until(saved.exists, 10, "anna.yaml")
    assert load_feedback_profile(str(saved)).warn_m == 6.0
    _set(warn, "5")
    _until(lambda: browser.find_element(By.ID, "A-render").is_enabled(), 10, "a valid form")
    browser.find_element(By.ID, "A-save").click()
    _until(lambda: browser.find_element(By.ID, "A-confirm").is_displayed(), 10, "the question")
    assert "already exists" in browser.find_element(By.ID, "A-confirm-text").text
    assert load_feedback_profile(str(saved)).warn_m == 6.0
    shot("overwrite-question")
    browser.find_element(By.ID, "A-overwrite").click()
    _until(lambda: load_feedback_profile(str(saved)).warn_m == 5.0, 10, "the overwrite")
    # The saved profile is offered as a start.
    _until(
        lambda: (
            "own/anna"
            in browser.execute_script(
                "return [...document.getElementById('B-start').options].map(o => o.value)"
            )
        ),
        10,
        "anna offered as a start",
    )
    violations = _axe(browser)
    assert violations == [], [
        (v["id"], v["help"], [n["target"] for n in v["nodes"]]) for v in violations
    ]
    _own_accessibility_checks(browser)
    shot("saved")


def _tab_to(driver: WebDriver, target: Callable[[WebElement], bool], back: bool = False) -> int:
    """Press Tab (or Shift+Tab) until the focused element satisfies `target`; the presses."""
    for n in range(1, 200):
        press = ActionChains(driver)
        if back:
            press = press.key_down(Keys.SHIFT).send_keys(Keys.TAB).key_up(Keys.SHIFT)
        else:
            press = press.send_keys(Keys.TAB)
        press.perform()
        if target(driver.switch_to.active_element):
            return n
    raise AssertionError("the control was never reached by keyboard")


def test_the_whole_fit_by_keyboard_alone(
    studio: dict[str, Any], browser: WebDriver, tmp_path: Path
) -> None:
    shot = Shots(browser, tmp_path)
    _open(browser, studio["url"])
    browser.find_element(By.TAG_NAME, "body").click()

    def has_id(i: str) -> Callable[[WebElement], bool]:
        return lambda el: el.get_attribute("id") == i

    _tab_to(browser, has_id("walk"))
    _keys(browser, Keys.HOME)  # the first walk: the sample
    assert Select(browser.find_element(By.ID, "walk")).first_selected_option.get_attribute(
        "value"
    ) == ("sample")
    _tab_to(browser, has_id("A-f-warn_m"))
    _retype(browser, "7")
    _tab_to(browser, has_id("A-render"), back=True)
    time.sleep(0.5)  # the form is checked as it changes
    _keys(browser, Keys.ENTER)
    _rendered(browser, "A")
    shot("keyboard-rendered")
    _tab_to(browser, lambda el: "mark" in (el.get_attribute("class") or ""))
    mark = browser.switch_to.active_element
    _keys(browser, Keys.ENTER)
    t = browser.execute_script("return document.getElementById('A-video').currentTime")
    assert abs(t - float(mark.get_attribute("data-t"))) < 0.15
    _tab_to(browser, has_id("A-name"))
    _retype(browser, "kbd")
    _tab_to(browser, has_id("A-save"))
    _keys(browser, Keys.ENTER)
    saved = studio["profiles"] / "kbd.yaml"
    _until(saved.exists, 10, "kbd.yaml")
    assert load_feedback_profile(str(saved)).warn_m == 7.0
    shot("keyboard-saved")
