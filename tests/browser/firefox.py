"""Firefox for the panel's browser tests, driven over Marionette, the remote protocol built into
Firefox (the one geckodriver itself speaks), with Mozilla's `marionette_driver` client.

Debian ships `firefox-esr` but no geckodriver, and a bench has no internet for Selenium Manager
to fetch one; Marionette needs neither. `Firefox` offers the part of Selenium's WebDriver
interface that test_panel.py uses, and raises Selenium's exceptions, so that its waits and
expected conditions work unchanged on either browser.
"""

import os
import re
import warnings
from pathlib import Path

from selenium.common import exceptions as se

with warnings.catch_warnings():
    # mozrunner imports telnetlib (for Android emulators, unused here), deprecated in Python 3.11.
    warnings.filterwarnings("ignore", "'telnetlib' is deprecated", DeprecationWarning)
    from marionette_driver import errors as mn
    from marionette_driver.marionette import Alert, Marionette

# Prefs beside those Marionette sets for automation: the page's console goes to Firefox's
# output (the gecko log), as its uncaught errors do ("JavaScript error: URL, line N: …").
PREFS = {"devtools.console.stdout.content": True}
JS_ERROR = re.compile(r"^JavaScript error: (\S+), line \d+: ")


def _selenium(exc):
    """The Selenium exception for a Marionette one, so that WebDriverWait ignores what it would
    ignore on Chromium."""
    if isinstance(exc, mn.NoSuchElementException):
        return se.NoSuchElementException(str(exc))
    if isinstance(exc, mn.StaleElementException):
        return se.StaleElementReferenceException(str(exc))
    if isinstance(exc, mn.NoAlertPresentException):
        return se.NoAlertPresentException(str(exc))
    return exc


class Element:
    def __init__(self, el):
        self._el = el

    @property
    def text(self):
        try:
            return self._el.text
        except mn.MarionetteException as e:
            raise _selenium(e) from e

    def get_attribute(self, name):
        """As Selenium's: the element's property of that name if it has one (`textContent`),
        else its attribute (`data-zone`, `class`)."""
        if name == "class":  # Selenium's special case: the property is className
            name = "className"
        try:
            value = self._el.get_property(name)
            return self._el.get_attribute(name) if value is None else value
        except mn.MarionetteException as e:
            raise _selenium(e) from e

    def click(self):
        try:
            self._el.click()
        except mn.MarionetteException as e:
            raise _selenium(e) from e


class _SwitchTo:
    def __init__(self, client):
        self._client = client

    @property
    def alert(self):
        alert = Alert(self._client)
        try:
            alert.text  # raises when no dialog is open
        except mn.NoAlertPresentException as e:
            raise _selenium(e) from e
        return alert


class Firefox:
    """Headless Firefox with a 1280 × 800 screen and window (its toolbars take part of the
    height, as on a real screen), its output in `gecko_log`."""

    def __init__(self, binary: str, gecko_log: Path):
        self._log = Path(gecko_log)
        self._log_read = 0
        # Firefox takes its environment from this process's when it starts: the headless screen
        # size goes in for that moment only (the emulator, started later, gets none of it).
        saved = dict(os.environ)
        os.environ.update(MOZ_HEADLESS_WIDTH="1280", MOZ_HEADLESS_HEIGHT="800")
        try:
            self._client = Marionette(bin=binary, headless=True, gecko_log=str(self._log), prefs=PREFS,
                                      startup_timeout=120)
            self._client.start_session()
        finally:
            os.environ.clear()
            os.environ.update(saved)
        self._client.set_window_rect(width=1280, height=800)
        self.switch_to = _SwitchTo(self._client)

    def set_page_load_timeout(self, seconds):
        self._client.timeout.page_load = seconds

    def get(self, url):
        self._client.navigate(url)

    def refresh(self):
        self._client.refresh()

    @property
    def current_url(self):
        return self._client.get_url()

    def get_window_size(self):
        rect = self._client.window_rect
        return {"width": rect["width"], "height": rect["height"]}

    def execute_script(self, script, *args):
        # sandbox=None: in the page's own scope, as WebDriver's Execute Script (window.ambPanel).
        return self._client.execute_script(script, script_args=list(args), sandbox=None)

    def execute_async_script(self, script, *args):
        return self._client.execute_async_script(script, script_args=list(args), sandbox=None)

    def find_element(self, by, value):
        try:
            return Element(self._client.find_element(by, value))
        except mn.MarionetteException as e:
            raise _selenium(e) from e

    def find_elements(self, by, value):
        return [Element(el) for el in self._client.find_elements(by, value)]

    def save_screenshot(self, path):
        Path(path).write_bytes(self._client.screenshot(format="binary"))
        return True

    def get_log(self, kind):
        """The lines Firefox wrote since the last call, as Chromium's browser log gives them:
        uncaught script errors as SEVERE `javascript` entries, the rest (the page's console
        among them) as INFO."""
        assert kind == "browser", kind
        with open(self._log, encoding="utf-8", errors="replace") as f:
            f.seek(self._log_read)
            text = f.read()
            self._log_read = f.tell()
        entries = []
        for line in text.splitlines():
            m = JS_ERROR.match(line)
            # Firefox's own scripts (chrome://, resource://) report through the same channel.
            if m and m.group(1).startswith(("http://", "https://")):
                entries.append({"level": "SEVERE", "source": "javascript", "message": line})
            else:
                entries.append({"level": "INFO", "source": "firefox", "message": line})
        return entries

    def quit(self):
        client, instance = self._client, self._client.instance
        try:
            client.cleanup()  # ends the session, stops Firefox, removes its profile
        finally:
            # Closing leaves a new, empty temporary profile behind (mozrunner's close(clean=True)
            # makes one): remove it now, and keep both objects' finalizers from doing it again
            # while the interpreter exits (they fail there, noisily).
            stray = instance.profile
            if stray is not None:
                stray.cleanup()
                stray.restore = False
            client.instance = None
