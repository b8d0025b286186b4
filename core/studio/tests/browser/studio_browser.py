"""Drives the studio page in real headless Chromium (Debian's chromium + chromedriver) with
Selenium, as a person would: pick a scenario, edit the form, run, watch frames arrive, drag the
PSO target, read the result, render a GIF, attach to a flying commander and land it.

usage: studio_browser.py simulate URL SCREENSHOT_DIR
       studio_browser.py flight URL SCREENSHOT_DIR COMMANDER_NAME N_DRONES

Every page must load without a console error; screenshots of every page go to SCREENSHOT_DIR.
Exits non-zero with the reason on the first failure. Waits are bounded (a hung page fails).
"""
import hashlib
import os
import sys
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select, WebDriverWait

LIMIT_S = 120


def browser():
    opts = webdriver.ChromeOptions()
    opts.binary_location = "/usr/bin/chromium"
    for flag in ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--window-size=1500,1000", "--user-data-dir=" + tempfile.mkdtemp(prefix="studio-chromium-")]:
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)


class Check:
    def __init__(self, driver, shots):
        self.d, self.shots = driver, shots
        os.makedirs(shots, exist_ok=True)

    def fail(self, why):
        self.shot("failure")
        sys.exit(f"FAIL: {why}")

    def wait(self, what, cond, limit=LIMIT_S):
        try:
            return WebDriverWait(self.d, limit, poll_frequency=0.1).until(lambda d: cond())
        except Exception as e:  # noqa: BLE001 - any failure of the condition is the test's failure
            self.fail(f"timed out waiting for {what}: {e!r}")

    def js(self, code):
        return self.d.execute_script(code)

    def shot(self, name):
        path = os.path.join(self.shots, name + ".png")
        self.d.save_screenshot(path)
        print("screenshot", path)

    def console_errors(self, allow=()):
        errs = [e for e in self.d.get_log("browser") if e["level"] == "SEVERE"]
        return [e for e in errs if not any(a in e["message"] for a in allow)]

    def no_console_errors(self, page, allow=()):
        errs = self.console_errors(allow)
        if errs:
            self.fail(f"console errors on {page}: {errs}")

    def canvas_hash(self, cid):
        return hashlib.sha1(self.js(f"return document.getElementById('{cid}').toDataURL()").encode()).hexdigest()

    def tab(self, name):
        self.d.find_element(By.CSS_SELECTOR, f'#tabs button[data-page="{name}"]').click()

    def set_field(self, key, value):
        inp = self.wait(f"field {key}", lambda: self.d.find_element(By.CSS_SELECTOR, f'#form input[data-key="{key}"]'))
        self.js(f"""const i = document.querySelector('#form input[data-key="{key}"]');
                    i.closest('details').open = true;""")
        inp.clear()
        inp.send_keys(value)
        self.js(f"""document.querySelector('#form input[data-key="{key}"]').dispatchEvent(new Event('change'))""")


def simulate(c, url):
    d = c.d
    d.get(url)
    c.wait("the shipped scenarios", lambda: len(Select(d.find_element(By.ID, "shipped")).options) > 3)
    c.wait("the pso form", lambda: d.find_elements(By.CSS_SELECTOR, '#form input[data-key="swarm.pso.c_local"]'))
    c.shot("simulate-form")
    c.no_console_errors("the simulate page")

    # An out-of-range value is refused with the loader's message (the 400 is expected here).
    c.set_field("swarm.pso.c_local", "1000")
    d.find_element(By.ID, "run").click()
    err = c.wait("the refusal", lambda: d.find_element(By.ID, "sim-error").is_displayed() and d.find_element(By.ID, "sim-error").text)
    if "outside the declared range [0, 100]" not in err or "swarm.pso.c_local" not in err:
        c.fail(f"refusal message: {err!r}")
    c.shot("simulate-refused")
    c.no_console_errors("the refused run", allow=("status of 400",))
    c.set_field("swarm.pso.c_local", "0.5")

    # A short PSO run, paced so that frames keep coming while we look.
    c.set_field("number", "30")
    c.set_field("time_max", "100")
    Select(d.find_element(By.ID, "speed")).select_by_value("5")
    before = c.canvas_hash("top")
    d.find_element(By.ID, "run").click()
    c.wait("the first frames", lambda: (c.js("return window.__studio && window.__studio.frames") or 0) >= 3)
    f1, m1, h1, h3 = c.js("return window.__studio.frames"), c.js("return window.__studio.metricRows"), c.canvas_hash("top"), c.canvas_hash("three")
    # Drag the target across the top view.
    top = d.find_element(By.ID, "top")
    ActionChains(d).move_to_element_with_offset(top, -60, 60).click_and_hold().move_by_offset(40, -30).move_by_offset(40, -30).release().perform()
    c.wait("more frames", lambda: c.js("return window.__studio.frames") >= f1 + 5)
    c.shot("simulate-running")
    f2, m2, h2, h4 = c.js("return window.__studio.frames"), c.js("return window.__studio.metricRows"), c.canvas_hash("top"), c.canvas_hash("three")
    if not (h1 != before and h2 != h1 and h4 != h3):
        c.fail("the canvases did not change between frames")
    if not m2 > m1 > 0:
        c.fail(f"the metric plot did not grow: {m1} → {m2}")
    print(f"frames {f1} → {f2}, metric rows {m1} → {m2}")
    c.wait("the end of the run", lambda: c.js("return window.__studio.end && window.__studio.end.state"), limit=LIMIT_S)
    end = c.js("return window.__studio.end")
    if end["state"] != "completed" or not end["run"]:
        c.fail(f"run end: {end}")
    c.wait("the result plots", lambda: c.js("""const imgs = [...document.querySelectorAll('#result img')];
        return imgs.length >= 3 && imgs.every(i => i.complete && i.naturalWidth > 0)"""))
    d.execute_script("document.getElementById('result').scrollIntoView()")
    c.shot("simulate-result")
    d.execute_script("window.scrollTo(0, 0); document.querySelector('#page-simulate .content').scrollTop = 0")
    c.no_console_errors("the finished run")

    # The runs page: the run is listed; render its GIF and show it.
    c.tab("runs")
    c.wait("the run list", lambda: d.find_elements(By.CSS_SELECTOR, f'.run-item[data-run="{end["run"]}"]'))
    d.find_element(By.CSS_SELECTOR, f'.run-item[data-run="{end["run"]}"]').click()
    c.wait("the run detail", lambda: d.find_elements(By.CSS_SELECTOR, '#run-detail button.render[data-view="both"]'))
    d.find_element(By.CSS_SELECTOR, '#run-detail button.render[data-view="both"]').click()
    c.wait("the GIF", lambda: c.js("const g = document.querySelector('#run-detail img.gif'); return g && g.complete && g.naturalWidth > 0"), limit=LIMIT_S)
    c.shot("runs")
    c.no_console_errors("the runs page")

    c.tab("flight")
    c.shot("flight-detached")
    c.no_console_errors("the flight page")


def flight(c, url, name, n):
    d = c.d
    d.get(url)
    c.tab("flight")
    box = d.find_element(By.ID, "cmd-name")
    box.clear()
    box.send_keys(name)
    d.find_element(By.ID, "attach").click()
    rows = lambda: d.find_elements(By.CSS_SELECTOR, "#drones tr[data-id]")
    c.wait(f"{n} drone rows", lambda: len(rows()) == n)
    modes = lambda: c.js("return window.__flight.status.drones.map(d => d.mode)")
    c.wait("the drones flying the algorithm", lambda: all(m == "algorithm" for m in modes()))
    c.shot("flight-attached")
    c.no_console_errors("the attached flight page")
    # Plugin swap and a parameter change, as `coflyers ctl swap` / `ctl set` send them.
    gen0 = c.js("return window.__flight.status.plugin_generation")
    d.find_element(By.ID, "swap-plugin").send_keys("vasarhelyi")
    d.find_element(By.ID, "swap-params").send_keys("v_flock=0.4")
    d.find_element(By.ID, "swap").click()
    c.wait("the swapped plugin", lambda: c.js("return window.__flight.status.plugin_generation") == gen0 + 1)
    d.find_element(By.ID, "set-params").click()
    time.sleep(0.5)
    if d.find_element(By.ID, "flight-error").is_displayed():
        c.fail("set parameters: " + d.find_element(By.ID, "flight-error").text)
    # Emergency asks first: cancel leaves the drones flying.
    d.find_element(By.CSS_SELECTOR, '#all-buttons button[data-cmd="emergency"]').click()
    c.wait("the confirmation", lambda: d.find_element(By.ID, "confirm").is_displayed())
    c.shot("flight-confirm")
    d.find_element(By.ID, "confirm-no").click()
    time.sleep(0.5)
    if any(m == "emergency" for m in modes()):
        c.fail("a cancelled emergency reached the commander")
    # One drone hovers from its row, then Land for all.
    # The table is redrawn at every poll: click in one script step (no stale element).
    c.js("""document.querySelector('#drones tr[data-id="0"] button[data-cmd="hover"]').click()""")
    c.wait("drone 0 hovering", lambda: modes()[0] == "hover")
    d.find_element(By.CSS_SELECTOR, '#all-buttons button[data-cmd="land"]').click()
    c.wait("every drone landed (idle, below 0.1 m)", lambda: c.js(
        "return window.__flight.status.drones.every(d => d.mode === 'idle' && d.position_m[2] < 0.1)"), limit=LIMIT_S)
    c.shot("flight-landed")
    c.no_console_errors("the flight page after landing")


def main():
    mode, url, shots = sys.argv[1], sys.argv[2], sys.argv[3]
    d = browser()
    try:
        c = Check(d, shots)
        if mode == "simulate":
            simulate(c, url)
        elif mode == "flight":
            flight(c, url, sys.argv[4], int(sys.argv[5]))
        else:
            sys.exit(f"unknown mode {mode}")
    finally:
        d.quit()
    print("PASS")


if __name__ == "__main__":
    main()
