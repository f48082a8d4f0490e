"""The live panel in real browsers (issue #26): `amb-hil demo --live` in headless Chromium and
headless Firefox, each test in both.

Runs the binary that `cargo build` made (`target/debug/amb-hil`, or `$AMB_HIL_BIN`); builds
nothing. Needs Debian's `chromium`, `chromium-driver` and `firefox-esr`, and the `selenium` and
`marionette_driver` of hil/requirements.txt (hil/setup installs them). The emulator runs on the
in-process loopback bus, so this runs natively (hil/test's browser step), not in user-mode Linux.

What it checks, against the running emulator:
- the page goes live (the stream's hello and samples), fits a 1280 × 800 window without
  scrolling, and its script logs no error;
- the orbit plot changes between two snapshots of its canvas a second apart, and says a zone;
- "start" on a fault, confirmed in the browser's dialog, makes `GET /api/faults` say it is
  active (a dismissed dialog sends nothing); "clear" ends it; "trip" is an operator trip in
  /metrics, "rearm" is answered;
- SIGTERM ends the emulator with exit status 0, and the token is in no log.

`AMB_HIL_BLESS=1` saves the page's screenshot to docs/panel.png (the README shows it).
"""

import json
import os
import queue
import re
import shutil
import signal
import socket
import subprocess
import threading
import time
import urllib.request
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.common.exceptions import TimeoutException
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
from selenium.webdriver.support import expected_conditions as EC
from selenium.webdriver.support.ui import WebDriverWait

from firefox import Firefox

ROOT = Path(__file__).resolve().parents[2]
URL_LINE = re.compile(r"^panel: (http://127\.0\.0\.1:(\d+)/#token=([0-9A-Za-z_-]+))\s*$")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1280,800",
]


def amb_hil_bin() -> Path:
    path = Path(os.environ.get("AMB_HIL_BIN") or ROOT / "target" / "debug" / "amb-hil")
    if not os.access(path, os.X_OK):
        pytest.fail(f"no amb-hil binary at {path}: run `cargo build --bin amb-hil` (or set AMB_HIL_BIN)")
    return path


def tool(*names: str) -> str:
    for name in names:
        found = shutil.which(name)
        if found:
            return found
    pytest.fail(f"none of {', '.join(names)} on PATH: hil/setup installs Debian's chromium, chromium-driver"
                " and firefox-esr")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Emulator:
    """`amb-hil demo --live --http 127.0.0.1:PORT` as a subprocess, its output read by threads."""

    def __init__(self, tmp: Path, port: int | None = None):
        self.port = port or free_port()
        self.runtime = runtime = tmp / "run"
        runtime.mkdir(mode=0o700)
        env = dict(os.environ, XDG_RUNTIME_DIR=str(runtime))
        cmd = [
            str(amb_hil_bin()), "demo", "--live", "--iface", "loopback",
            "--out", str(tmp / "out"), "--http", f"127.0.0.1:{self.port}",
        ]
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, env=env, cwd=tmp,
        )
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self.lines: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, args=(self.proc.stdout, self.stdout, True), daemon=True).start()
        threading.Thread(target=self._read, args=(self.proc.stderr, self.stderr, False), daemon=True).start()
        self.url, self.token = self._wait_for_url(timeout_s=60)
        self.base = f"http://127.0.0.1:{self.port}"

    def _read(self, stream, into, forward):
        for line in stream:
            into.append(line)
            if forward:
                self.lines.put(line)
        if forward:
            self.lines.put(None)

    def _wait_for_url(self, timeout_s):
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.5)
            except queue.Empty:
                continue
            if line is None:
                break
            m = URL_LINE.match(line)
            if m:
                assert int(m.group(2)) == self.port, line
                return m.group(1), m.group(3)
        self.stop(signal.SIGKILL)
        pytest.fail("amb-hil demo --live printed no `panel: http://…/#token=…` line\nstdout:\n"
                    + "".join(self.stdout) + "\nstderr:\n" + "".join(self.stderr))

    def get(self, path):
        with urllib.request.urlopen(self.base + path, timeout=5) as r:
            return json.load(r)

    def stop(self, sig=signal.SIGTERM, timeout_s=30):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


@pytest.fixture(scope="module", params=["chromium", "firefox"])
def driver(request, tmp_path_factory):
    """The browser, started before the emulator: its start-up burst of CPU would otherwise fall
    on the run's first seconds (on two cores, with a debug build, that costs the loop trips).
    Every test runs in Chromium (WebDriver) and then in Firefox (Marionette, firefox.py)."""
    if request.param == "firefox":
        browser = Firefox(tool("firefox-esr", "firefox"), tmp_path_factory.mktemp("firefox") / "gecko.log")
        browser.set_page_load_timeout(30)
        try:
            browser.get("about:blank")
            yield browser
        finally:
            browser.quit()
        return
    opts = webdriver.ChromeOptions()
    opts.binary_location = tool("chromium", "chromium-browser")
    for flag in CHROMIUM_FLAGS:
        opts.add_argument(flag)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    # The Debian driver, named: Selenium Manager then fetches nothing.
    driver = webdriver.Chrome(options=opts, service=Service(tool("chromedriver")))
    driver.set_page_load_timeout(30)
    try:
        driver.get("about:blank")
        yield driver
    finally:
        driver.quit()


@pytest.fixture(scope="module")
def emulator(driver, tmp_path_factory):
    emu = Emulator(tmp_path_factory.mktemp("panel"))
    yield emu
    emu.stop(signal.SIGKILL)


@pytest.fixture(scope="module")
def browser(driver, emulator):
    driver.get(emulator.url)
    return driver


def wait(driver, seconds, cond, what):
    try:
        return WebDriverWait(driver, seconds, poll_frequency=0.1).until(cond)
    except TimeoutException:
        pytest.fail(f"after {seconds} s: {what() if callable(what) else what}")


def poll_until(seconds, what, fn):
    end = time.monotonic() + seconds
    while True:
        value = fn()
        if value:
            return value
        assert time.monotonic() < end, f"after {seconds} s: {what}"
        time.sleep(0.05)


def js_errors(driver):
    return [e for e in driver.get_log("browser") if e.get("level") == "SEVERE" and e.get("source") == "javascript"]


def token_file(emulator, rig):
    return emulator.runtime / "amb-hil" / f"{rig['rig']}.http-token"


def test_the_page_goes_live(emulator, browser):
    wait(browser, 30, EC.text_to_be_present_in_element((By.ID, "conn"), "live"),
         lambda: "the connection badge says live: " + browser.find_element(By.ID, "conn").text)
    rig = emulator.get("/api/rig")
    # docs/api.md: the token is kept in a file of mode 0600 in the runtime directory.
    tf = token_file(emulator, rig)
    assert tf.read_text().strip() == emulator.token
    assert tf.stat().st_mode & 0o777 == 0o600, oct(tf.stat().st_mode)
    # One orbit plot per sensor of the rig.
    canvases = browser.find_elements(By.CSS_SELECTOR, "#orbits canvas[data-sensor]")
    assert [c.get_attribute("data-sensor") for c in canvases] == rig["sensors"]
    # The supervision panel shows the status the server gives.
    state = emulator.get("/api/status")["supervisor"]["state"]
    assert state in ("waiting", "armed", "tripped", "rearming")
    wait(browser, 5, lambda d: d.find_element(By.ID, "sup-state").get_attribute("textContent") in
         ("waiting", "armed", "tripped", "rearming"), "the supervisor state is shown")
    # The token went from the address bar into sessionStorage, not into the page's URL.
    assert "token" not in browser.current_url
    assert browser.execute_script("return sessionStorage.getItem('amb-hil.token')") == emulator.token
    # A reload keeps the token (the fault test below runs on the reloaded page) and goes live again.
    browser.refresh()
    wait(browser, 30, EC.text_to_be_present_in_element((By.ID, "conn"), "live"),
         lambda: "live again after a reload: " + browser.find_element(By.ID, "conn").text)
    assert "token" not in browser.current_url
    assert browser.execute_script("return sessionStorage.getItem('amb-hil.token')") == emulator.token
    assert js_errors(browser) == []


def test_everything_fits_1280x800(browser):
    size = browser.get_window_size()
    assert (size["width"], size["height"]) == (1280, 800)
    dims = browser.execute_script(
        "const e = document.documentElement;"
        "return [e.scrollWidth, e.scrollHeight, innerWidth, innerHeight];")
    sw, sh, iw, ih = dims
    assert sw <= iw and sh <= ih, f"the page scrolls: content {sw}×{sh}, window {iw}×{ih}"
    # Nothing sits outside the viewport either (an element can overflow a fixed-size box).
    outside = browser.execute_script("""
        const out = [];
        for (const id of ['orbits', 'traces', 'supbox', 'loopbox', 'faultsbox', 'btn-rearm', 'btn-trip']) {
          const r = document.getElementById(id).getBoundingClientRect();
          if (r.width === 0 || r.height === 0 || r.left < 0 || r.top < 0 ||
              r.right > innerWidth + 0.5 || r.bottom > innerHeight + 0.5) out.push(id);
        }
        return out;""")
    assert outside == []


SNAPSHOT = """
const c = document.querySelector('#orbits canvas[data-sensor]');
return c.toDataURL('image/png');
"""
PIXELS_CHANGED = """
const [a, b] = arguments;
const load = (u) => new Promise((ok) => { const i = new Image(); i.onload = () => ok(i); i.src = u; });
const done = arguments[arguments.length - 1];
Promise.all([load(a), load(b)]).then(([ia, ib]) => {
  const px = (img) => { const c = document.createElement('canvas'); c.width = img.width; c.height = img.height;
    const x = c.getContext('2d'); x.drawImage(img, 0, 0); return x.getImageData(0, 0, c.width, c.height).data; };
  const pa = px(ia), pb = px(ib);
  let n = 0;
  for (let i = 0; i < pa.length; i += 4)
    if (pa[i] !== pb[i] || pa[i + 1] !== pb[i + 1] || pa[i + 2] !== pb[i + 2] || pa[i + 3] !== pb[i + 3]) n++;
  done([n, pa.length / 4]);
});
"""


def test_the_orbit_plot_moves(emulator, browser):
    wait(browser, 30, lambda d: int(d.find_element(By.CSS_SELECTOR, "#orbits canvas[data-sensor]")
                                    .get_attribute("data-trail-points") or 0) > 10,
         "the orbit plot has a trail")
    a = browser.execute_script(SNAPSHOT)
    t_a = emulator.get("/api/status")["time_s"]
    time.sleep(1.0)
    b = browser.execute_script(SNAPSHOT)
    t_b = emulator.get("/api/status")["time_s"]
    assert t_b > t_a, "the run's time went on"
    changed, total = browser.execute_async_script(PIXELS_CHANGED, a, b)
    print(f"orbit canvas: {changed} of {total} pixels changed in 1 s ({t_a:.2f} → {t_b:.2f} s of the run)")
    assert a != b and changed > 0, "the orbit plot did not change in a second of the run"
    orbit = browser.find_element(By.CSS_SELECTOR, "#orbits canvas[data-sensor]")
    rig = emulator.get("/api/rig")
    if rig.get("clearance_m") is not None:
        assert orbit.get_attribute("data-zone") in ("A", "B", "C", "D")
    peak = float(orbit.get_attribute("data-peak-um"))
    assert 0.0 <= peak < 1e4, peak
    assert orbit.get_attribute("data-whirl") in ("forward", "backward", "none")
    # The traces are drawn too.
    blank = browser.execute_script("""
        return ['tr-disp', 'tr-curr', 'tr-speed'].filter((id) => {
          const c = document.getElementById(id), d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
          for (let i = 3; i < d.length; i += 4) if (d[i] !== 0) return false;
          return true; });""")
    assert blank == []


def test_screenshot(emulator, browser):
    """With AMB_HIL_BLESS=1, docs/panel.png: the page once the run-up is over (its last 5 s
    hold the end of it)."""
    if os.environ.get("AMB_HIL_BLESS") != "1":
        pytest.skip("AMB_HIL_BLESS=1 writes docs/panel.png")
    if isinstance(browser, Firefox):
        pytest.skip("docs/panel.png is Chromium's")
    poll_until(30, "the run reaches 6 s", lambda: emulator.get("/api/status")["time_s"] >= 6.0)
    time.sleep(0.3)
    out = ROOT / "docs" / "panel.png"
    assert browser.save_screenshot(str(out)), out
    s = emulator.get("/api/status")
    print(f"blessed {out} at {s['time_s']:.2f} s: {s['supervisor']['trips']} trips, "
          f"{s['loop']['overruns']} overruns, {s['contacts']} contacts")


FIGURES = """
const [turns, radius, speed, cx, cy] = arguments;
const xs = [], ys = [], n = Math.round(200 * Math.abs(turns));
for (let i = 0; i <= n; i++) {
  const th = 2 * Math.PI * turns * i / n;
  xs.push(cx + radius * Math.cos(th)); ys.push(cy + radius * Math.sin(th));
}
return window.ambPanel.orbitFigures(xs, ys, speed);
"""


def test_the_orbit_figures_follow_the_drop_analysis(emulator, browser):
    """The page's whirl and zone, on orbits made here, by the conventions of
    crates/amb-studies/src/commission/whirl.rs (x toward y with a positive speed is forward,
    |net turns| < 0.5 is none) and ISO 14839-2 (the peak radius against 0.3/0.4/0.5 · C_min)."""
    fig = lambda turns, r, speed, cx=0.0, cy=0.0: browser.execute_script(FIGURES, turns, r, speed, cx, cy)
    assert fig(2, 5.0, 10.0)["whirl"] == "forward"
    assert fig(2, 5.0, -10.0)["whirl"] == "backward"
    assert fig(-2, 5.0, 10.0)["whirl"] == "backward"
    assert fig(-2, 5.0, -10.0)["whirl"] == "forward"
    assert fig(2, 5.0, 0.0)["whirl"] == "none"  # no spin to compare with
    assert fig(0.3, 5.0, 10.0)["whirl"] == "none"  # less than half a turn
    # About an offset centre (a rotor sagging under gravity) the sense is the same.
    f = fig(2, 3.0, 10.0, -20.0, -20.0)
    assert f["whirl"] == "forward" and abs(f["turns"] - 2.0) < 0.01, f
    rig = emulator.get("/api/rig")
    if rig.get("clearance_m") is None:
        return
    zl = {k: v * 1e6 for k, v in rig["zone_limits_m"].items()}  # µm
    c = rig["clearance_m"] * 1e6
    assert abs(zl["A/B"] - 0.3 * c) < 1e-6 * c and abs(zl["C/D"] - 0.5 * c) < 1e-6 * c, zl
    for r, zone in ((0.9 * zl["A/B"], "A"), (1.1 * zl["A/B"], "B"), (1.1 * zl["B/C"], "C"), (1.1 * zl["C/D"], "D")):
        assert fig(1, r, 10.0)["zone"] == zone, (r, zl)
    speed_hz = 10.0
    assert browser.execute_script("return window.ambPanel.trailSeconds(arguments[0])", speed_hz) == 2.0 / speed_hz
    assert browser.execute_script("return window.ambPanel.trailSeconds(0)") == 0.2


def fault_state(emulator, name):
    return next(f["active"] for f in emulator.get("/api/faults") if f["name"] == name)


def click_fault(browser, name, action):
    browser.find_element(By.CSS_SELECTOR, f'#faultlist li[data-fault="{name}"] button[data-action="{action}"]').click()
    return wait(browser, 5, EC.alert_is_present(), f"{action} {name} asks for confirmation")


def test_a_fault_started_from_the_panel_is_active(emulator, browser):
    faults = emulator.get("/api/faults")
    assert faults, "the live demo's scenario has no faults to start"
    name = faults[0]["name"]
    assert faults[0]["active"] is False, faults
    wait(browser, 10, lambda d: d.find_elements(By.CSS_SELECTOR, f'#faultlist li[data-fault="{name}"]'),
         f"the panel lists the fault {name}")

    # Dismissed: nothing is sent.
    click_fault(browser, name, "start").dismiss()
    wait(browser, 3, EC.text_to_be_present_in_element((By.ID, "result"), "cancelled"), "cancelled is shown")
    time.sleep(0.5)
    assert fault_state(emulator, name) is False

    # Accepted: the POST with the token, the server's line shown, the fault active.
    click_fault(browser, name, "start").accept()
    wait(browser, 5, lambda d: d.find_element(By.ID, "result").text.startswith("202"),
         lambda: "the server's answer is shown: " + browser.find_element(By.ID, "result").text)
    print("start answer:", browser.find_element(By.ID, "result").text)
    end = time.monotonic() + 5
    while not fault_state(emulator, name):
        assert time.monotonic() < end, f"/api/faults does not say {name} is active"
        time.sleep(0.05)
    wait(browser, 3, lambda d: "active" in d.find_element(By.CSS_SELECTOR, f'#faultlist li[data-fault="{name}"]')
         .get_attribute("class"), "the panel marks the fault active")

    click_fault(browser, name, "clear").accept()
    wait(browser, 5, lambda d: d.find_element(By.ID, "result").text.startswith("202"), "clear is answered")
    end = time.monotonic() + 5
    while fault_state(emulator, name):
        assert time.monotonic() < end, f"/api/faults still says {name} is active after clear"
        time.sleep(0.05)
    assert js_errors(browser) == []


def panel_state(browser):
    return browser.find_element(By.ID, "sup-state").get_attribute("textContent")


def operator_trips(emulator):
    with urllib.request.urlopen(emulator.base + "/metrics", timeout=5) as r:
        text = r.read().decode()
    m = re.search(r'^amb_hil_trips_total\{cause="operator"\} (\d+)', text, re.M)
    assert m, "no amb_hil_trips_total{cause=\"operator\"} in /metrics"
    return int(m.group(1))


def panel_trips(browser):
    """The supervision panel's `trips` figure."""
    return browser.execute_script("""
        for (const dt of document.querySelectorAll('#sup-kv dt'))
          if (dt.textContent === 'trips') return Number(dt.nextElementSibling.textContent);
        return null;""")


def panel_figure(browser, name, where="sup-kv"):
    """The text the panel shows for `name` in the list `where`."""
    return browser.execute_script("""
        for (const dt of document.querySelectorAll('#' + arguments[1] + ' dt'))
          if (dt.textContent === arguments[0]) return dt.nextElementSibling.textContent;
        return null;""", name, where)


def test_the_supervision_figures_are_shown_against_their_limits(emulator, browser):
    """Heartbeat age against its timeout, E2E's window against its limit, the rate check, the
    loop delay and the bus load: the figures of /api/status, read against /api/rig."""
    rig = emulator.get("/api/rig")
    lim = rig["supervision"]
    wait(browser, 10, lambda d: (panel_figure(d, "E2E link") or "").startswith("valid"),
         lambda: "the link is valid: " + str(panel_figure(browser, "E2E link")))
    link = panel_figure(browser, "E2E link")
    assert f"of {lim['window']} (max {lim['window_max_errors']})" in link, link
    heartbeat = panel_figure(browser, "heartbeat")
    assert heartbeat.endswith(f" ms of {1000 * lim['heartbeat_timeout_s']:.0f} ms"), heartbeat
    age_ms = float(heartbeat.split(" ms")[0])
    assert 0 <= age_ms <= 1000 * lim["heartbeat_timeout_s"], heartbeat
    assert panel_figure(browser, "rate check") == f"ok, {rig['rate_hz']:g} Hz said"
    assert panel_figure(browser, "watchdog") == f"{1000 * lim['watchdog_s']:.1f} ms"
    tau = panel_figure(browser, "loop delay τ p99", "loop-kv")
    assert re.fullmatch(r"[0-9.]+ µs · p50 [0-9.]+ µs", tau), tau
    # The bus load: the recent one needs two polls; both are percentages below 100.
    wait(browser, 5, lambda d: not panel_figure(d, "bus load", "loop-kv").startswith("—"),
         lambda: "a recent bus load: " + panel_figure(browser, "bus load", "loop-kv"))
    load = panel_figure(browser, "bus load", "loop-kv")
    m = re.fullmatch(r"([0-9.]+) % now · ([0-9.]+) % mean", load)
    assert m and 0 < float(m.group(1)) < 100 and 0 < float(m.group(2)) < 100, load
    assert js_errors(browser) == []


def test_trip_and_rearm_from_the_panel(emulator, browser):
    """`trip` trips the supervision by the operator (the demo's simulated controller asks for a
    re-arm at once, so the trip shows in the counts rather than in a lasting state); `rearm` is
    queued and answered."""
    before = emulator.get("/api/status")["supervisor"]
    operator = operator_trips(emulator)
    browser.find_element(By.ID, "btn-trip").click()
    wait(browser, 5, EC.alert_is_present(), "trip asks for confirmation").accept()
    wait(browser, 5, lambda d: d.find_element(By.ID, "result").text.startswith("202"),
         lambda: "trip is answered: " + browser.find_element(By.ID, "result").text)
    print("trip answer:", browser.find_element(By.ID, "result").text)
    poll_until(5, "/metrics counts one operator trip more", lambda: operator_trips(emulator) == operator + 1)
    after = emulator.get("/api/status")["supervisor"]
    assert after["trips"] > before["trips"] and after["last_trip_s"] is not None, (before, after)
    wait(browser, 3, lambda d: (panel_trips(d) or 0) >= after["trips"],
         lambda: f"the panel shows {after['trips']} trips: {panel_trips(browser)}")

    browser.find_element(By.ID, "btn-rearm").click()
    wait(browser, 5, EC.alert_is_present(), "rearm asks for confirmation").accept()
    wait(browser, 5, lambda d: d.find_element(By.ID, "result").text.startswith("202"),
         lambda: "rearm is answered: " + browser.find_element(By.ID, "result").text)
    poll_until(10, "the supervision is armed after rearm",
               lambda: emulator.get("/api/status")["supervisor"]["state"] == "armed")
    wait(browser, 3, lambda d: panel_state(d) == "armed", lambda: "the panel says armed: " + panel_state(browser))
    assert js_errors(browser) == []


def test_sigterm_ends_the_run_with_exit_0(emulator, browser):
    tf = token_file(emulator, emulator.get("/api/rig"))
    code = emulator.stop(signal.SIGTERM, timeout_s=30)
    assert code == 0, "exit status %s\nstderr:\n%s" % (code, "".join(emulator.stderr))
    # The page notices: the stream's end (or its loss) is shown, not a live badge.
    wait(browser, 10, lambda d: d.find_element(By.ID, "conn").text.startswith(("run ended", "disconnected")),
         lambda: "the panel shows the run ended: " + browser.find_element(By.ID, "conn").text)
    assert not tf.exists(), f"{tf} is left behind"
    # The token appears once, in the URL line, and in no log.
    out = "".join(emulator.stdout)
    assert out.count(emulator.token) == 1, "the token is printed more than once"
    assert emulator.token not in "".join(emulator.stderr)
    assert emulator.token not in " ".join(e.get("message", "") for e in browser.get_log("browser"))


def test_the_page_goes_live_again_when_the_run_restarts(emulator, browser, tmp_path):
    """After the run above ended, a new run on the same address: the same page, not reloaded,
    reconnects by itself and shows the new run (its step starts again from 0)."""
    assert emulator.proc.poll() is not None, "the first run has ended"
    ended_at = emulator_step_shown(browser)
    second = Emulator(tmp_path, port=emulator.port)
    try:
        wait(browser, 30, EC.text_to_be_present_in_element((By.ID, "conn"), "live"),
             lambda: "live again: " + browser.find_element(By.ID, "conn").text)
        poll_until(10, "the page shows the new run's steps", lambda: emulator_step_shown(browser) not in (None, ended_at))
        wait(browser, 10, lambda d: d.find_element(By.ID, "sup-state").get_attribute("textContent") in
             ("waiting", "armed", "tripped", "rearming"), "the supervisor state is shown")
        assert js_errors(browser) == []
    finally:
        second.stop()


def emulator_step_shown(browser):
    """The step the page's header shows (`5 kHz, step 12 345`), or None."""
    m = re.search(r"step ([0-9  ,]+)", browser.find_element(By.ID, "h-rate").text)
    return int(re.sub(r"[^0-9]", "", m.group(1))) if m else None
