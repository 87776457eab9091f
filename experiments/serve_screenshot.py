"""A screenshot of the `founder-gym serve` page after one prompt's rollout, taken in
headless Chromium (Debian's chromium and chromedriver).

    python experiments/serve_screenshot.py RUN --agent AGENT --prompt "..." --task TASK \
        --out docs/serve_cheetah.png
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

from founder_gym.serve.app import background_server
from founder_gym.serve.session import ServeSession

WAIT_S = 1800.0


def screenshot(run: str, agent: str, prompt: str, task: str, out: Path, width: int) -> Path:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import Select

    options = webdriver.ChromeOptions()
    options.binary_location = shutil.which("chromium") or "chromium"
    for flag in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu"):
        options.add_argument(flag)
    options.add_argument(f"--window-size={width},1000")
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=options)
    loaded = "const i = document.getElementById(arguments[0]); return i && i.complete && i.naturalWidth > 0;"
    try:
        with background_server(ServeSession(run, agent)) as url:
            driver.get(url)
            time.sleep(1.0)
            driver.find_element("id", "prompt").send_keys(prompt)
            Select(driver.find_element("id", "task")).select_by_value(task)
            driver.find_element("id", "run-agent").click()
            deadline = time.time() + WAIT_S
            shown = ("reward-plot", "comparison-chart-image")
            while time.time() < deadline and not all(
                driver.execute_script(loaded, i) for i in shown
            ):
                if "error" in driver.find_element("id", "message").get_attribute("class"):
                    raise RuntimeError(driver.find_element("id", "message").text)
                time.sleep(0.5)
            time.sleep(1.0)
            height = driver.execute_script("return document.body.scrollHeight")
            driver.set_window_size(width, height + 400)  # the window's frame is not page
            out.parent.mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(out))
    finally:
        driver.quit()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("--agent", required=True)
    p.add_argument("--prompt", required=True)
    p.add_argument("--task", required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--width", type=int, default=1280)
    args = p.parse_args()
    print(f"wrote {screenshot(args.run, args.agent, args.prompt, args.task, args.out, args.width)}")


if __name__ == "__main__":
    main()
