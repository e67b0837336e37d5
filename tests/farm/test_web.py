"""The farm server's JSON API and map page, on the small known farm, behind the HMI's login: the API
over HTTP, and the page in a real headless Chromium (Debian chromium + chromium-driver, Selenium)."""
from __future__ import annotations

import os
import urllib.request

import pytest

from farm.migrate import migrate
from chromium import headless_chromium
from farm.web.server import FarmWeb
from farm_helpers import DAY2, load_known_farm
from gateway.accounts import Accounts
from waiting import wait_until

PASSWORDS = {"ada": "admin-pass-1", "vera": "viewer-pass-1"}


@pytest.fixture(scope="module")
def farm_web(postgres, tmp_path_factory):
    dsn = postgres.create_database("farm_web")
    migrate(dsn)
    load_known_farm(dsn)
    accounts_file = tmp_path_factory.mktemp("farm-web") / "accounts.sqlite"
    made = Accounts(accounts_file)          # the HMI's accounts file, made as the HMI makes it
    made.create("ada", PASSWORDS["ada"], "admin")
    made.create("vera", PASSWORDS["vera"], "viewer")
    made.close()
    with FarmWeb(dsn, accounts_file) as web:
        yield web


def client(web: FarmWeb, who: str | None = None):
    import sys
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(__file__)), "hmi"))
    from hmi_helpers import Client             # the HMI tests' client: cookie jar, Origin, CSRF
    c = Client(web.url)
    if who is not None:
        code, body = c.login(who, PASSWORDS[who])
        assert code == 200, body
    return c


def test_the_api_refuses_without_a_session(farm_web):
    anon = client(farm_web)
    for path in ("api/blocks", "api/totals?by=block", "api/blocks/B1/trees", "api/blocks/B1/sprayed", "api/sprayers",
                 "api/rejected", "api/session"):
        code, body = anon.get(path)
        assert code == 401, (path, code, body)
        assert body["error"] == "not logged in"
    code, body = anon.post("api/login", {"name": "vera", "password": "wrong-password"})
    assert code == 401 and body["error"] == "wrong name or password"


def test_a_viewer_reads_the_farm_figures(farm_web):
    vera = client(farm_web, "vera")
    code, body = vera.get("api/totals?by=block")
    assert code == 200
    assert [(r["block"], r["litres"], r["area_m2"]) for r in body["rows"]] == [("B1", 45.0, 600.0), ("B2", 10.0, 400.0)]
    code, body = vera.get(f"api/totals?by=product,sprayer&from={DAY2}&block=B1")
    assert body["rows"] == [{"product": "sulphur", "sprayer": "s1", "litres": 20.0, "area_m2": 200.0, "passes": 1}]
    code, body = vera.get("api/blocks/B1/trees")
    assert code == 200 and body["survey_id"] == "new" and len(body["features"]) == 2
    code, body = vera.get(f"api/blocks/B1/sprayed?from={DAY2}")
    assert [f["properties"]["l_per_m3"] for f in body["features"]] == [0.8]
    code, body = vera.get("api/blocks")
    assert [b["block"] for b in body["blocks"]] == ["B1", "B2"]


def test_bad_requests_are_refused_naming_what(farm_web):
    vera = client(farm_web, "vera")
    assert vera.get("api/totals?by=colour") == (400, {"error": "by: 'colour': a comma-separated list of block, product, "
                                                                "day, sprayer, each at most once", "field": "by"})
    code, body = vera.get("api/totals?from=29.05.2026")
    assert code == 400 and body["field"] == "from" and "not a date YYYY-MM-DD" in body["error"]
    code, body = vera.get("api/blocks/B2/trees")
    assert code == 404 and body["error"] == "block 'B2': no survey (tree map) received"
    assert vera.get("api/rejected")[0] == 403                          # admins only
    assert client(farm_web, "ada").get("api/rejected") == (200, {"count": 0, "latest": []})
    code, body = vera.post("api/logout", {}, headers={"X-CSRF-Token": "forged"})
    assert code == 403 and "X-CSRF-Token" in body["error"]
    req = urllib.request.Request(farm_web.url + "api/session", headers={"Host": "evil.example:80"})
    with pytest.raises(urllib.error.HTTPError) as exc:
        urllib.request.urlopen(req, timeout=5)
    assert exc.value.code == 421
    other = client(farm_web)
    other.origin = "http://evil.example"
    assert other.post("api/login", {"name": "vera", "password": PASSWORDS["vera"]})[0] == 403
    assert vera.post("api/logout", {})[0] == 200
    assert vera.get("api/blocks")[0] == 401


# ------------------------------------------------------------ the page in a browser
@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    yield from headless_chromium(tmp_path_factory.mktemp("chromium-profile"), 1400, 900)


def css(driver, selector: str):
    return driver.find_elements("css selector", selector)


def tree_fills(driver) -> dict:
    """Tree -> fill colour on the map, read in one script (the map may be redrawn between two reads)."""
    return driver.execute_script("return Object.fromEntries([...document.querySelectorAll('#map circle.tree')]"
                                 ".map((c) => [c.dataset.tree, getComputedStyle(c).fill]))")


RGB = {"#abd9e9": "rgb(171, 217, 233)", "#2c7bb6": "rgb(44, 123, 182)", "#bbb": "rgb(187, 187, 187)"}


def test_the_page_needs_a_login_then_draws_the_block_and_its_trees(browser, farm_web):
    browser.delete_all_cookies()
    browser.get(farm_web.url)
    wait_until(lambda: css(browser, "#login")[0].is_displayed(), what="the login screen")
    assert css(browser, "#map circle") == []                          # nothing drawn before a login
    css(browser, "#login-name")[0].send_keys("vera")
    css(browser, "#login-password")[0].send_keys("wrong-password")
    css(browser, "#login-submit")[0].click()
    wait_until(lambda: css(browser, "#login-message")[0].text == "wrong name or password", what="the refusal")
    css(browser, "#login-password")[0].clear()
    css(browser, "#login-password")[0].send_keys(PASSWORDS["vera"])
    css(browser, "#login-submit")[0].click()
    wait_until(lambda: len(css(browser, "#map circle.tree")) == 2, what="the two trees of B1's latest survey")
    assert not css(browser, "#login")[0].is_displayed()
    trees = {c.get_attribute("data-tree"): c for c in css(browser, "#map circle.tree")}
    assert set(trees) == {"T1", "T2"}
    # T1 got 0.8 l/m3 on day 2 (the latest pass over it), T2 0.4 l/m3 on day 1: both coloured as sprayed
    assert tree_fills(browser) == {"T1": RGB["#abd9e9"], "T2": RGB["#2c7bb6"]}      # as drawn, after the style sheet
    assert "0.80 l/m³" in trees["T1"].find_element("css selector", "title").get_attribute("textContent")
    # the offline base: outline, the row, a metric grid and a scale bar, all drawn from the data
    assert len(css(browser, "#map polygon.outline")) == 1
    assert [r.get_attribute("data-row") for r in css(browser, "#map polyline.row-line")] == ["R1"]
    grid = [t.get_attribute("textContent") for t in css(browser, "#map .grid text")]
    assert grid and all(t.endswith(" m") for t in grid)
    assert css(browser, "#map .scale text")[0].get_attribute("textContent").endswith(" m")
    # T2 is 5.56 m north of T1: on the screen, above it by 5.56 m at the scale bar's px per m
    y1, y2 = float(trees["T1"].get_attribute("cy")), float(trees["T2"].get_attribute("cy"))
    step_m = float(css(browser, "#map .scale text")[0].get_attribute("textContent").split()[0])
    px_per_m = float(css(browser, "#map .scale rect")[0].get_attribute("width")) / step_m
    assert (y1 - y2) / px_per_m == pytest.approx(5.56, rel=0.02)
    rows = [[td.text for td in tr.find_elements("css selector", "td")] for tr in css(browser, "#blocks-table tbody tr")]
    assert rows == [["B1", "45.0", "0.060", "750.0", "2"], ["B2", "10.0", "0.040", "250.0", "1"]]
    # a date range: only day 2's pass, so T2 is unsprayed (grey) in it
    browser.execute_script(f"document.querySelector('#from').value = '{DAY2}'")
    css(browser, "#apply")[0].click()
    wait_until(lambda: tree_fills(browser) == {"T1": RGB["#abd9e9"], "T2": RGB["#bbb"]}, what="T2 grey from day 2 on")
    errors = [e for e in browser.get_log("browser") if e.get("source") == "javascript"]
    assert not errors, errors
