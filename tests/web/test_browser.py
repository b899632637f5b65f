"""The therapist flow in a real browser: Selenium driving Debian's headless Chromium through
Debian's chromedriver, against ``rehab serve``'s app under uvicorn on 127.0.0.1.

Sign in -> create a patient -> upload a rendered recording -> wait for perception (progress bar)
-> review (scrub the overlay frames, 3D path, joint angles) -> approve -> assign -> run a session
on the simulated robot and press STOP while it moves -> run it again to the end -> report ->
progress page. No browser console error along the way (the CSP would report a blocked script
or style there), and every resource comes from the app itself (no CDN).

``REHAB_WEB_SCREENSHOTS=DIR`` also saves the main pages' screenshots there (docs/web.md's are
made so: ``REHAB_WEB_SCREENSHOTS=docs/web pytest tests/web/test_browser.py``).
"""

from __future__ import annotations

import os
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from .conftest import CLIP, PASSWORD, zip_folder

pytest.importorskip("selenium")
pytest.importorskip("uvicorn")

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = (
    "/usr/bin/chromedriver"  # Debian's; Selenium's own driver download cannot work offline
)
T0 = time.monotonic()
#: longest wait for a page state [s]
WAIT_S = 120.0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    import uvicorn

    from rehablfd.store.clinic import ClinicStore
    from rehablfd.web.app import create_app
    from rehablfd.web.config import WebConfig
    from rehablfd.web.security import hash_password

    # real time at twice the speed: slow enough to press STOP while the arm moves, quick for CI
    config = WebConfig(
        data_dir=tmp_path_factory.mktemp("browserdata"),
        realtime=True,
        sim_speed=2.0,
        calibration_repetitions=1,
    )
    config.prepare()
    with ClinicStore.open(config.db_path) as store:
        store.add_user("therapist1", "therapist", hash_password(PASSWORD))
    port = _free_port()
    srv = uvicorn.Server(
        uvicorn.Config(create_app(config), host="127.0.0.1", port=port, log_level="warning")
    )
    th = threading.Thread(target=srv.run, daemon=True)
    th.start()
    end = time.monotonic() + 30
    while not srv.started:
        assert time.monotonic() < end, "uvicorn did not start"
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    srv.should_exit = True
    th.join(timeout=30)


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    if not (Path(CHROMIUM).is_file() and Path(CHROMEDRIVER).is_file()):
        pytest.skip(
            "Debian's chromium and chromium-driver are not installed (scripts/setup.sh installs them)"
        )
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--window-size=1280,900",
        "--disable-dev-shm-usage",
        f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


@pytest.fixture(scope="module")
def clip_zip_file(clip_folder: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("upload") / "elbow_flexion_demo.zip"
    path.write_bytes(zip_folder(clip_folder))
    return path


class Pages:
    def __init__(self, driver: Any, base: str) -> None:
        from selenium.webdriver.common.by import By
        from selenium.webdriver.support.ui import WebDriverWait

        self.d, self.base, self.By, self._wait = driver, base, By, WebDriverWait
        self.shots = os.environ.get("REHAB_WEB_SCREENSHOTS")

    def go(self, path: str) -> None:
        self.d.get(self.base + path)

    def el(self, css: str) -> Any:
        return self.d.find_element(self.By.CSS_SELECTOR, css)

    def wait(self, condition: Any, timeout: float = WAIT_S) -> Any:
        from selenium.common.exceptions import TimeoutException

        try:
            return self._wait(self.d, timeout, poll_frequency=0.2).until(condition)
        except TimeoutException:
            raise AssertionError(
                f"timed out after {timeout} s on {self.d.current_url}; browser console: "
                f"{self.d.get_log('browser')}"
            ) from None

    def wait_css(self, css: str, timeout: float = WAIT_S) -> Any:
        return self.wait(lambda d: d.find_element(self.By.CSS_SELECTOR, css), timeout)

    def text(self, css: str) -> str:
        return str(self.el(css).text)

    def fill(self, css: str, value: str) -> None:
        e = self.el(css)
        e.clear()
        e.send_keys(value)

    def shot(self, name: str) -> None:
        print(f"{time.monotonic() - T0:7.1f} s  {name}")
        if self.shots:
            Path(self.shots).mkdir(parents=True, exist_ok=True)
            self.d.save_screenshot(str(Path(self.shots) / f"{name}.png"))

    def console_errors(self, expected_status: tuple[int, ...] = ()) -> list[str]:
        """SEVERE console messages, less the favicon and the pages this test asked for that answer
        with an error status on purpose (``expected_status``: e.g. 401 for a wrong password)."""
        expected = tuple(f"status of {s} " for s in expected_status)
        return [
            e["message"]
            for e in self.d.get_log("browser")
            if e["level"] == "SEVERE"
            and "favicon.ico" not in e["message"]
            and not any(x in e["message"] for x in expected)
        ]

    def foreign_resources(self) -> list[str]:
        names = self.d.execute_script(
            "return performance.getEntriesByType('resource').map(e => e.name)"
        )
        return [n for n in names if not n.startswith(self.base)]


@pytest.mark.slow
def test_therapist_flow_in_chromium(server: str, browser: Any, clip_zip_file: Path) -> None:
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import Select

    p = Pages(browser, server)
    errors: list[str] = []

    def checked(page_name: str, *expected_status: int) -> None:
        errors.extend(f"{page_name}: {m}" for m in p.console_errors(expected_status))
        assert p.foreign_resources() == [], page_name

    # anonymous: the app sends the browser to the login page
    p.go("/patients/P-0042")
    p.wait(lambda d: "/login" in d.current_url)
    p.shot("login")
    p.fill("#name", "therapist1")
    p.fill("#password", "wrong password")
    p.el("#sign-in").click()
    assert "wrong name or password" in p.wait_css("#login-error").text
    p.fill("#name", "therapist1")
    p.fill("#password", PASSWORD)
    p.el("#sign-in").click()
    p.wait(
        lambda d: d.current_url.rstrip("/").endswith("/patients/P-0042")
    )  # back where it was going
    assert "not found" in p.text("#error-message")
    checked("login", 401, 404)  # the wrong password's page, the patient not made yet

    # a patient
    p.go("/")
    p.fill("#patient_id", "P-0042")
    p.fill("#limb_length_m", "0.58")
    p.el("#create-patient").click()
    p.wait(lambda d: d.current_url.endswith("/patients/P-0042"))

    # upload, perception with its progress bar, the review page
    p.go("/")
    p.el("#upload-file").send_keys(str(clip_zip_file))
    p.el("#upload-button").click()
    p.wait(lambda d: "/recordings/" in d.current_url, 60)
    p.wait(
        lambda d: (
            d.find_elements(p.By.CSS_SELECTOR, "#scrub")
            or p.text("#job-status").startswith("perceiving")
        ),
        60,
    )
    p.shot("perception")
    browser.refresh()  # the job goes on; the page finds it again
    p.wait_css("#scrub")
    checked("review")
    frames_before = p.el("#overlay").get_attribute("src")
    p.el("#scrub").send_keys(Keys.END)
    p.wait(lambda d: p.el("#overlay").get_attribute("src") != frames_before, 10)
    assert p.text("#scrub-time").startswith("t = ") and p.text("#scrub-time") != "t = 0.00 s"
    p.wait(lambda d: d.find_elements(p.By.CSS_SELECTOR, "#fig-path .main-svg"), 30)
    p.wait(lambda d: d.find_elements(p.By.CSS_SELECTOR, "#fig-angles .main-svg"), 30)
    assert "elbow flexion" in p.text("#rom")
    p.shot("review")
    browser.execute_script("document.getElementById('fig-path').scrollIntoView()")
    p.shot("review-figures")
    p.fill("#trim-end", f"{CLIP['duration_s'] - 0.2:.2f}")
    p.el("#approve").click()
    p.wait(lambda d: d.current_url.rstrip("/") == server)
    assert "elbow_flexion_demo" in p.text("#exercises")

    # assign (slow passive, so that STOP comes while the arm moves) and run
    p.go("/patients/P-0042")
    Select(p.el("#assign-mode")).select_by_visible_text("passive")
    p.fill("#assign-alpha", "0.4")
    p.el("#assign-button").click()
    p.wait_css("#assignments")
    p.el("#assignments button.run").click()
    p.wait(lambda d: "/live/" in d.current_url)
    p.wait(lambda d: p.text("#live-status") == "running", 90)
    p.wait(lambda d: int(p.text("#live-progress-text").rstrip(" %") or 0) >= 25, 30)
    p.wait(lambda d: d.find_elements(p.By.CSS_SELECTOR, "#fig-force .main-svg"), 10)
    p.shot("live")
    p.el("#stop").click()
    p.wait(lambda d: p.el("#live-done").is_displayed(), 30)
    assert p.text("#live-outcome") == "aborted"
    assert "stopped by the operator" in p.text("#live-reason")
    progress_at_stop = int(p.text("#live-progress-text").rstrip(" %"))
    assert 0 < progress_at_stop < 100
    checked("live (stopped)")

    # again, to the end, and its report
    p.go("/patients/P-0042")
    p.wait(lambda d: p.el("#assignments button.run").is_enabled(), 30)
    p.el("#assignments button.run").click()
    p.wait(lambda d: "/live/" in d.current_url)
    p.wait(lambda d: p.el("#live-done").is_displayed(), 120)
    assert p.text("#live-outcome") == "completed"
    p.wait(lambda d: p.el("#report-link").is_displayed(), 60)
    p.shot("live-completed")
    checked("live (completed)")
    p.el("#report-link").click()
    p.wait(lambda d: "/report" in d.current_url)
    assert "rehab-lfd session" in browser.title
    p.shot("report")

    # progress over the sessions
    p.go("/patients/P-0042/progress")
    p.wait(lambda d: d.find_elements(p.By.CSS_SELECTOR, "#fig-progress .main-svg"), 30)
    rows = browser.find_elements(p.By.CSS_SELECTOR, "#progress-table tr")
    assert len(rows) == 3  # header + the stopped and the completed session
    p.shot("progress")
    checked("progress")
    p.go("/patients/P-0042")
    p.shot("patient")
    p.go("/")
    p.shot("dashboard")
    checked("patient and dashboard")
    assert errors == []
    p.el("#logout").click()
    p.wait(lambda d: "/login" in d.current_url)
    p.go("/")
    p.wait(lambda d: "/login" in d.current_url)
