"""The HMI in a real headless Chromium (Debian chromium + chromium-driver, driven by Selenium)
against the gateway service and the soft PLC: what the operator sees and what a click does."""
from __future__ import annotations

import os
import shutil
import socket

import pytest

import hmi
from gateway.plc.link import ModbusLink
from gateway.service import GatewayService
from hmi_helpers import wait_until

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROME_ARGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--window-size=1280,800")


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.access(p, os.X_OK)]
    if missing:
        reason = f"{', '.join(missing)} missing: install the Debian packages chromium chromium-driver " \
                 f"(bash scripts/install.sh as root)"
        if os.environ.get("CI") == "true":
            pytest.fail(reason)
        pytest.skip(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    for arg in CHROME_ARGS:
        options.add_argument(arg)
    profile = tmp_path_factory.mktemp("chromium-profile")
    options.add_argument(f"--user-data-dir={profile}")
    # an explicit driver path: Selenium Manager never runs, nothing is downloaded
    driver = webdriver.Chrome(options=options, service=Service(executable_path=CHROMEDRIVER))
    driver.set_page_load_timeout(10)
    # the cab display's size as the page's viewport (the window size would include the browser's frame)
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                           {"width": 1280, "height": 800, "deviceScaleFactor": 1, "mobile": False})
    yield driver
    driver.quit()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture
def page(browser, service, field):
    browser.get(service.url)
    wait_until(lambda: _text(browser, "#link") == "PLC OK", what="the page showing a live PLC")
    yield browser
    errors = [e for e in browser.get_log("browser") if e.get("source") == "javascript"]
    assert not errors, errors


def _text(driver, css: str) -> str:
    return driver.find_element("css selector", css).text


def _classes(driver, css: str) -> set[str]:
    return set((driver.find_element("css selector", css).get_attribute("class") or "").split())


def _open_sections(driver, side: str) -> list[bool]:
    return [("open" in _classes(driver, f"#sec-{side}-{k}")) for k in range(1, 6)]


def _plc_sections(sim, side: str) -> list[bool]:
    return [bool(sim.get(f"do_sec_{side}_{k}")) for k in range(1, 6)]


def test_page_shows_the_sprayer_status(page, sim):
    f = sim.field
    wait_until(lambda: _text(page, "#speed") == f"{f.speed_mps * 3.6:.1f}", what="the speed readout")
    wait_until(lambda: _text(page, "#pressure") == f"{f.pump_bar:.1f}", what="the pressure readout")
    assert _text(page, "#flow") == "0.0"
    assert "active" in _classes(page, '.mode[data-mode="off"]')
    assert "active" in _classes(page, '.source[data-source="optical"]')
    assert _open_sections(page, "left") == [False] * 5 and _open_sections(page, "right") == [False] * 5
    assert _text(page, "#alarms") == "none"
    rows = [r.get_attribute("data-mode") for r in page.find_elements("css selector", "#totals tbody tr")]
    assert sorted(rows) == ["conventional", "sensor"]


def test_clicking_sensor_sets_the_plc_mode_and_canopy_lights_sections(page, sim, tmp_path):
    page.find_element("css selector", '.mode[data-mode="sensor"]').click()
    wait_until(lambda: sim.get("st_mode") == 2, what="st_mode = 2 in the PLC")
    wait_until(lambda: "active" in _classes(page, '.mode[data-mode="sensor"]'), what="SENSOR shown active")
    assert "active" not in _classes(page, '.mode[data-mode="off"]')
    # canopy in front of the left optical sensor only: the left sections its height covers open
    sim.canopy = (True, False)
    wait_until(lambda: any(_open_sections(page, "left")), what="a left section lit")
    wait_until(lambda: _open_sections(page, "left") == _plc_sections(sim, "left"), what="the page matching the PLC")
    left = _open_sections(page, "left")
    assert left[0] and not left[-1], left          # 2.6 m of canopy: the lowest sections, not the top one
    assert _open_sections(page, "right") == [False] * 5
    assert "on" in _classes(page, "#lamp-left") and "on" not in _classes(page, "#lamp-right")
    assert "open" in _classes(page, "#main-valve")
    assert "SPRAYING" in _text(page, "#activity")
    shot = tmp_path / "hmi_sensor_left_canopy.png"
    page.save_screenshot(str(shot))
    print(f"screenshot: {shot}")
    sim.canopy = (False, False)
    wait_until(lambda: not any(_open_sections(page, "left")), what="the sections dark again")


def test_dropped_estop_is_shown_as_an_alarm(page, sim, tmp_path):
    page.find_element("css selector", '.mode[data-mode="conventional"]').click()
    wait_until(lambda: all(_open_sections(page, "right")), what="conventional mode spraying")
    sim.estop_ok = False
    wait_until(lambda: page.find_elements("css selector", '#alarms li[data-name="ALM_ESTOP"]'), what="the e-stop alarm")
    assert _text(page, '#alarms li[data-name="ALM_ESTOP"]') == "EMERGENCY STOP"
    assert _text(page, "#alarm-pill") == "1 ALARM"
    wait_until(lambda: not any(_open_sections(page, "right") + _open_sections(page, "left")), what="every section shut")
    assert "open" not in _classes(page, "#main-valve")
    shot = tmp_path / "hmi_estop.png"
    page.save_screenshot(str(shot))
    print(f"screenshot: {shot}")
    sim.estop_ok = True
    wait_until(lambda: _text(page, "#alarms") == "none", what="the alarm cleared")


def test_a_refused_command_is_shown(page, service):
    page.execute_script("send({mode: 'turbo'})")
    wait_until(lambda: "mode" in _text(page, "#message") and "turbo" in _text(page, "#message"),
               what="the refusal on the page")


def test_link_down_is_shown(browser, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with GatewayService(lambda: ModbusLink("127.0.0.1", port, timeout=0.5), tmp_path / "book.sqlite",
                        static_dir=hmi.STATIC_DIR, retry_s=0.2) as svc:
        browser.get(svc.url)
        wait_until(lambda: _text(browser, "#link").startswith("PLC LINK DOWN"), what="the link-down banner")
        assert f"127.0.0.1:{port}" in _text(browser, "#link")
        assert _text(browser, "#pressure") == "—" and "nolink" in _classes(browser, "body")
        assert _text(browser, '#alarms li[data-name="LINK"]') == "No data from the PLC"
        shot = tmp_path / "hmi_link_down.png"
        browser.save_screenshot(str(shot))
        print(f"screenshot: {shot}")
