"""The HMI in a real headless Chromium (Debian chromium + chromium-driver, driven by Selenium)
against the gateway service and the soft PLC: what the operator sees and what a click does,
who may click, and what a page from elsewhere cannot do."""
from __future__ import annotations

import os
import socket
import threading
from functools import partial
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

import pytest

import hmi
from gateway.accounts import MAX_FAILED
from gateway.logbook import Logbook
from gateway.plc.link import ModbusLink
from gateway.service import GatewayService
from chromium import headless_chromium
from hmi_helpers import PASSWORDS, make_accounts, wait_until

@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    for driver in headless_chromium(tmp_path_factory.mktemp("chromium-profile"), 1280, 800):
        # the cab display's size as the page's viewport (the window size would include the browser's frame)
        driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                               {"width": 1280, "height": 800, "deviceScaleFactor": 1, "mobile": False})
        yield driver


def _login(driver, url: str, name: str, password: str | None = None) -> None:
    """Through the login screen, as a person would (cookies are per host, not per port: start clean)."""
    driver.delete_all_cookies()
    driver.get(url)
    wait_until(lambda: driver.find_element("css selector", "#login").is_displayed(), what="the login screen")
    _type(driver, "#login-name", name)
    _type(driver, "#login-password", password or PASSWORDS[name])
    driver.find_element("css selector", "#login-submit").click()


def _type(driver, css: str, text: str) -> None:
    el = driver.find_element("css selector", css)
    el.clear()
    el.send_keys(text)


@pytest.fixture
def page(browser, service, field):
    _login(browser, service.url, "otto")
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


def _replace(driver, css: str, text: str) -> None:
    """Select what the field holds and type over it, in one focus (as a finger on the field does)."""
    from selenium.webdriver.common.keys import Keys
    el = driver.find_element("css selector", css)
    el.click()
    el.send_keys(Keys.CONTROL, "a")
    el.send_keys(text)


def test_the_operator_sets_the_dose_and_a_bad_one_is_refused_with_the_reason(page, sim):
    _replace(page, "#dose", "0,04")                   # a decimal comma, as a keypad may give
    page.find_element("css selector", "#dose-set").click()
    wait_until(lambda: abs(sim.get("cfg_dose_l_m3") - 0.04) < 1e-6, what="the dose in the PLC")
    wait_until(lambda: page.find_element("css selector", "#dose").get_attribute("value") == "0.04",
               what="the dose shown from the status")
    for typed, reason in (("-0.03", "would spray nothing"), ("7", "outside"), ("lots", "not a number")):
        _replace(page, "#dose", typed)
        page.find_element("css selector", "#dose-set").click()
        wait_until(lambda: reason in _text(page, "#message"), what=f"the refusal of {typed!r}")
        assert abs(sim.get("cfg_dose_l_m3") - 0.04) < 1e-6   # the good dose stays
    assert _text(page, "#max-speed") == "—"                # not dosing: no speed limit to show


def test_link_down_is_shown(browser, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with GatewayService(lambda: ModbusLink("127.0.0.1", port, timeout=0.5), tmp_path / "book.sqlite",
                        static_dir=hmi.STATIC_DIR, retry_s=0.2) as svc:
        make_accounts(svc)
        _login(browser, svc.url, "vera")
        wait_until(lambda: _text(browser, "#link").startswith("PLC LINK DOWN"), what="the link-down banner")
        assert f"127.0.0.1:{port}" in _text(browser, "#link")
        assert _text(browser, "#pressure") == "—" and "nolink" in _classes(browser, "body")
        assert _text(browser, '#alarms li[data-name="LINK"]') == "No data from the PLC"
        shot = tmp_path / "hmi_link_down.png"
        browser.save_screenshot(str(shot))
        print(f"screenshot: {shot}")


def _commands(service, since: int = 0):
    book = Logbook(service.logbook_path)
    try:
        return book.commands(since)
    finally:
        book.close()


def _last_id(service) -> int:
    entries = _commands(service)
    return entries[-1].id if entries else 0


def test_login_shows_who_is_logged_in_and_logout_ends_it(browser, service, field):
    _login(browser, service.url, "otto", "not-the-password")
    wait_until(lambda: "wrong name or password" in _text(browser, "#login-message"), what="the refusal")
    assert not browser.find_element("css selector", "#user").is_displayed()
    _type(browser, "#login-password", PASSWORDS["otto"])
    browser.find_element("css selector", "#login-submit").click()
    wait_until(lambda: _text(browser, "#user") == "otto (operator)", what="the user shown")
    wait_until(lambda: _text(browser, "#link") == "PLC OK", what="the live PLC")
    assert not browser.find_element("css selector", "#login").is_displayed()
    browser.find_element("css selector", "#logout").click()
    wait_until(lambda: browser.find_element("css selector", "#login").is_displayed(), what="the login screen again")
    status = browser.execute_async_script("fetch('/api/status').then(r => arguments[0](r.status))")
    assert status == 401


def test_a_viewer_sees_the_sprayer_but_may_not_command_it(browser, service, field):
    _login(browser, service.url, "vera")
    wait_until(lambda: _text(browser, "#link") == "PLC OK", what="the live PLC")
    assert _text(browser, "#user") == "vera (viewer)"
    button = browser.find_element("css selector", '.mode[data-mode="conventional"]')
    assert not button.is_enabled()
    browser.execute_script("send({mode: 'conventional'})")
    wait_until(lambda: "operator" in _text(browser, "#message"), what="the refusal on the page")
    assert field.get("cmd_mode") == 0


def test_a_command_without_login_is_refused(browser, service, field):
    browser.delete_all_cookies()
    browser.get(service.url)
    wait_until(lambda: browser.find_element("css selector", "#login").is_displayed(), what="the login screen")
    before = _last_id(service)
    status = browser.execute_async_script("""
        fetch('/api/command', {method: 'POST', headers: {'Content-Type': 'application/json'},
                               body: JSON.stringify({mode: 'conventional'})}).then(r => arguments[0](r.status))""")
    assert status == 401
    assert field.get("cmd_mode") == 0
    [entry] = _commands(service, before)
    assert entry.user is None and not entry.accepted and "not logged in" in entry.reason


EVIL_PAGE = """<!DOCTYPE html><html><body><h1>Free orchard tips</h1>
<form id="f" method="POST" enctype="text/plain" action="TARGET/api/command">
<input name='{"source":"auto","x":"' value='"}'></form>
<script>
fetch("TARGET/api/command", {method: "POST", mode: "no-cors", credentials: "include",
      headers: {"Content-Type": "text/plain"}, body: '{"source":"auto"}'})
  .finally(() => { document.title = "sent"; document.getElementById("f").submit(); });
</script></body></html>"""


def test_a_page_from_another_origin_cannot_command(browser, service, field, tmp_path):
    _login(browser, service.url, "ada")
    wait_until(lambda: _text(browser, "#link") == "PLC OK", what="the admin logged in")
    (tmp_path / "evil.html").write_text(EVIL_PAGE.replace("TARGET", service.url.rstrip("/")))
    evil = ThreadingHTTPServer(("127.0.0.1", 0), partial(SimpleHTTPRequestHandler, directory=str(tmp_path)))
    thread = threading.Thread(target=evil.serve_forever, daemon=True)
    thread.start()
    before = _last_id(service)
    try:
        # same host, another port: the same site, so the SameSite cookie goes along; the Origin check refuses
        browser.get(f"http://127.0.0.1:{evil.server_address[1]}/evil.html")
        entries = wait_until(lambda: (e := _commands(service, before)) and len(e) >= 2 and e,
                             what="both forged requests reaching the gateway")
    finally:
        evil.shutdown()
        evil.server_close()
    assert all(not e.accepted and e.user == "ada" and "cross-origin" in e.reason for e in entries), entries
    assert f"127.0.0.1:{evil.server_address[1]}" in entries[0].reason
    assert field.get("cmd_source") == 1                    # still optical


def test_lock_out_after_repeated_wrong_passwords(browser, service, field):
    service.accounts.create("lisa", "lisa-pass-12", "viewer")
    _login(browser, service.url, "lisa", "wrong-0")
    for k in range(1, MAX_FAILED):
        wait_until(lambda: "wrong name or password" in _text(browser, "#login-message"), what=f"refusal {k}")
        browser.execute_script("document.querySelector('#login-message').textContent = ''")
        _type(browser, "#login-password", f"wrong-{k}")
        browser.find_element("css selector", "#login-submit").click()
    wait_until(lambda: "locked" in _text(browser, "#login-message"), what="the lock-out")
    browser.execute_script("document.querySelector('#login-message').textContent = ''")
    _type(browser, "#login-password", "lisa-pass-12")
    browser.find_element("css selector", "#login-submit").click()
    wait_until(lambda: "locked" in _text(browser, "#login-message"), what="the right password refused too")
    assert browser.find_element("css selector", "#login").is_displayed()
    shot_dir = os.environ.get("HMI_SHOTS")
    if shot_dir:
        browser.save_screenshot(os.path.join(shot_dir, "hmi_locked.png"))


def test_first_run_setup_link_makes_the_admin(browser, tmp_path):
    with GatewayService(lambda: ModbusLink("127.0.0.1", 1, timeout=0.2), tmp_path / "book.sqlite",
                        static_dir=hmi.STATIC_DIR, retry_s=0.5) as svc:
        browser.delete_all_cookies()
        browser.get(svc.url)
        wait_until(lambda: "setup link" in _text(browser, "#login-help"), what="the no-account notice")
        assert not browser.find_element("css selector", "#login-submit").is_enabled()
        browser.get(f"{svc.url}#setup={svc.accounts.setup_token}")
        browser.refresh()
        wait_until(lambda: "First run" in _text(browser, "#login-title"), what="the setup form")
        _type(browser, "#login-name", "boss")
        _type(browser, "#login-password", "boss-password")
        _type(browser, "#login-repeat", "boss-password")
        browser.find_element("css selector", "#login-submit").click()
        wait_until(lambda: _text(browser, "#user") == "boss (admin)", what="the new admin logged in")
        assert "#setup" not in browser.current_url
        assert [a["name"] for a in svc.accounts.list()] == ["boss"]


def test_a_plc_running_another_build_is_an_alarm_and_nothing_is_written(browser, sim, tmp_path):
    import dataclasses

    from gateway.plc.exchange_map import load
    from gateway.commands import BUILD_ALARM
    other = dataclasses.replace(load(), build_id=(load().build_id + 1) % (1 << 32))
    with GatewayService(lambda: ModbusLink("127.0.0.1", sim.port, exchange=other), tmp_path / "logbook.sqlite",
                        exchange=other, static_dir=hmi.STATIC_DIR) as svc:
        make_accounts(svc)
        _login(browser, svc.url, "otto")
        wait_until(lambda: browser.find_elements("css selector", f'#alarms li[data-name="{BUILD_ALARM}"]'),
                   what="the build alarm on the page")
        shown = browser.find_element("css selector", f'#alarms li[data-name="{BUILD_ALARM}"]').text
        assert "another program version" in shown, shown       # words for the operator, not the code
        mode = sim.get("st_mode")
        other_mode = "sensor" if mode == 1 else "conventional"
        browser.find_element("css selector", f'.mode[data-mode="{other_mode}"]').click()
        wait_until(lambda: "build" in _text(browser, "#message"), what="the refusal on the page")
        assert "nothing is written" in _text(browser, "#message")
        assert sim.get("st_mode") == mode


def test_without_a_farm_link_the_farm_panel_stays_hidden(page):
    assert not page.find_element("css selector", "#farm-panel").is_displayed()


def test_the_operator_sets_the_job_and_sees_the_farm_link(browser, sim, mosquitto, tmp_path):
    import json
    import sqlite3

    from gateway.farmlink.link import FarmOptions
    from gateway.farmlink.messages import Job
    from gateway.farmlink.publisher import PublisherSettings
    book = tmp_path / "logbook.sqlite"

    def acknowledged_jobs() -> list[dict]:
        """The job commands in the outbox that the broker has acknowledged."""
        db = sqlite3.connect(str(book))
        try:
            rows = db.execute("SELECT payload FROM farm_outbox WHERE topic LIKE '%/command' AND sent_at IS NOT NULL")
            return [d for (p,) in rows if (d := json.loads(p))["action"] == "job"]
        finally:
            db.close()
    farm = FarmOptions(mosquitto.url, "sp-hmi", Job("B1", "copper"),
                       PublisherSettings(reconnect_min_s=1, reconnect_max_s=1, status_period_s=1.0))
    with GatewayService(lambda: ModbusLink("127.0.0.1", sim.port), book, static_dir=hmi.STATIC_DIR,
                        farm=farm) as svc:
        make_accounts(svc)
        _login(browser, svc.url, "otto")
        wait_until(lambda: _text(browser, "#farm-link").startswith("Farm link connected"),
                   what="the farm link shown connected")
        assert browser.find_element("css selector", "#job-block").get_attribute("value") == "B1"
        assert browser.find_element("css selector", "#job-product").get_attribute("value") == "copper"
        _replace(browser, "#job-block", "B2")
        _replace(browser, "#job-product", "sulfur")
        browser.find_element("css selector", "#job-set").click()
        wait_until(lambda: svc.status()["job"] == {"block": "B2", "product": "sulfur"}, what="the job in the gateway")
        wait_until(lambda: any(d["user"] == "otto" and d["accepted"] and d["detail"] == {"block": "B2", "product": "sulfur"}
                               for d in acknowledged_jobs()), what="the operator's job command acknowledged by the broker")
        _replace(browser, "#job-block", "x" * 200)
        browser.find_element("css selector", "#job-set").click()
        wait_until(lambda: "job.block" in _text(browser, "#job-message"), what="the refusal on the page")
        assert svc.status()["job"] == {"block": "B2", "product": "sulfur"}       # the good job stays
        mosquitto.stop()
        wait_until(lambda: _text(browser, "#farm-link").startswith("Farm link connecting"), timeout_s=15,
                   what="the farm link shown down")
        assert "warn" in _classes(browser, "#farm-link")
        _login(browser, svc.url, "vera")
        wait_until(lambda: browser.find_element("css selector", "#farm-panel").is_displayed(),
                   what="the farm panel for a viewer")
        assert not browser.find_element("css selector", "#job-set").is_enabled()
    errors = [e for e in browser.get_log("browser") if e.get("source") == "javascript"]
    assert not errors, errors
